"""The model file an estimator is logged with (MLflow "models from code"): MLflow copies it into
the model folder and runs it on load; ``load_context`` then reads the ``estimator`` artifact."""

from mlflow.models import set_model

from mvvbench.estimate.mlflow_model import EstimatorModel

set_model(EstimatorModel())
