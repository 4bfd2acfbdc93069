"""An :class:`~mvvbench.estimate.estimator.Estimator` as an MLflow model: logged, registered and loaded.

:class:`EstimatorModel` is the ``mlflow.pyfunc`` wrapper (the model file MLflow runs on load is
``pyfunc_model.py``, beside this module); :func:`log_estimator` logs an estimator into a run
(and registers it); :func:`load_estimator` reads one back from ``models:/NAME/VERSION``,
``runs:/RUN/PATH``, an MLflow model folder or an estimator folder (docs/estimate.md).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import mlflow.pyfunc
import numpy as np

from mvvbench.estimate.estimator import ESTIMATOR_FILE, Estimates, Estimator, EstimatorFormatError, capture_bone_offsets

ARTIFACT_KEY = "estimator"  # the artifact (the estimator's folder) the pyfunc model reads
MODEL_NAME = "estimator"  # the logged model's name inside the run
MODEL_CODE = Path(__file__).parent / "pyfunc_model.py"  # logged as code, not as a pickle of the wrapper
# Runtime requirements written into the MLmodel (explicit: inferring them imports and times the model).
REQUIREMENTS = (
    "mvvbench",
    "torch",
    "numpy",
    "scipy",
    "scikit-learn",
    "gpytorch",
    "opencv-python-headless",
    "mcap",
    "mcap-protobuf-support",
    "foxglove-schemas-protobuf",
    "pandas",
)


class EstimatorModel(mlflow.pyfunc.PythonModel):
    """``mlflow.pyfunc`` wrapper of an :class:`Estimator` (artifact ``estimator``: its folder).

    ``predict`` takes a DataFrame with a ``capture`` column (a capture path: its cameras and
    volume, and its frames) and optional ``frame`` (int: that frame only) and ``views`` (list of
    one frame's encoded JPEG/PNG views, camera order, instead of the capture's images) columns.
    It returns one row per frame: ``frame_index``, ``positions_m`` (63 floats: 21 joints x, y, z,
    world metres), ``rotations_wxyz`` (84 floats, or None for a regression) and ``variance`` (NaN without).
    A capture without ``frame`` is estimated in one batch, as Table 2 evaluates it.
    """

    # The explicit signature() is the schema: no type-hint validation (MLflow reads this flag in
    # PythonModel.__init_subclass__ and otherwise warns that predict has no type hints).
    _skip_type_hint_validation = True

    def __init__(self, estimator: Estimator | None = None) -> None:
        self.estimator = estimator

    def load_context(self, context: Any) -> None:
        self.estimator = Estimator.load(context.artifacts[ARTIFACT_KEY])

    # No annotations on predict: MLflow would read them as a second schema.
    def predict(self, context, model_input, params=None):  # noqa: ANN001, ANN201
        import pandas as pd

        from mvvbench.capture.reader import open_capture

        rows = []
        fronts: dict[str, Any] = {}  # one front end (projection map) per capture of the input
        for record in pd.DataFrame(model_input).to_dict("records"):
            frame, views = record.get("frame"), record.get("views")
            with open_capture(record["capture"]) as capture:
                if not _missing(views):
                    if str(capture.path) not in fronts:
                        fronts[str(capture.path)] = self.estimator.front_end(capture)
                    histogram, centroid = self.estimator.frame_volume(fronts[str(capture.path)], [bytes(v) for v in views])
                    index = np.array([-1 if _missing(frame) else int(frame)])
                    bones = None if _missing(frame) else capture_bone_offsets(capture, index, self.estimator.skeleton)
                    estimates = self.estimator.estimate(histogram[None], centroid[None], bones)
                else:
                    index = np.arange(capture.frame_count) if _missing(frame) else np.array([int(frame)])
                    estimates = self.estimator.estimate_capture(capture, frames=index)
            rows += estimate_rows(index, estimates)
        return pd.DataFrame(rows, columns=list(OUTPUT_COLUMNS))


def _missing(value: Any) -> bool:
    """An absent optional input column value (None, or pandas' NaN for a missing cell)."""
    return value is None or (isinstance(value, float) and np.isnan(value))


OUTPUT_COLUMNS = ("frame_index", "positions_m", "rotations_wxyz", "variance")


def estimate_rows(frame_index: np.ndarray, estimates: Estimates) -> list[dict[str, Any]]:
    """One output row per frame (``EstimatorModel.predict``'s columns)."""
    rows = []
    for k, frame in enumerate(frame_index):
        rotations = None if estimates.rotations is None else estimates.rotations[k].reshape(-1).tolist()
        variance = np.nan if estimates.variance is None else float(estimates.variance[k])
        rows.append(
            {
                "frame_index": int(frame),
                "positions_m": estimates.positions[k].reshape(-1).tolist(),
                "rotations_wxyz": rotations,
                "variance": variance,
            }
        )
    return rows


def signature() -> Any:
    """The pyfunc signature: input columns ``capture``, ``frame``, ``views``; output as ``estimate_rows``."""
    from mlflow.models import ModelSignature
    from mlflow.types.schema import Array, ColSpec, DataType, Schema

    inputs = Schema(
        [
            ColSpec(DataType.string, "capture"),
            ColSpec(DataType.long, "frame", required=False),
            ColSpec(Array(DataType.binary), "views", required=False),
        ]
    )
    outputs = Schema(
        [
            ColSpec(DataType.long, "frame_index"),
            ColSpec(Array(DataType.double), "positions_m"),
            ColSpec(Array(DataType.double), "rotations_wxyz", required=False),
            ColSpec(DataType.double, "variance", required=False),
        ]
    )
    return ModelSignature(inputs=inputs, outputs=outputs)


def load_estimator(uri: str, *, tracking_uri: str | None = None) -> Estimator:
    """An estimator from ``models:/NAME/VERSION``, ``runs:/RUN/PATH``, an MLflow model folder
    (holding ``MLmodel``) or an estimator folder (holding ``estimator.json``)."""
    local = Path(uri).expanduser()
    if local.is_dir() and (local / ESTIMATOR_FILE).is_file():
        return Estimator.load(local)
    if not uri.startswith(("models:/", "runs:/")) and not (local / "MLmodel").is_file():
        raise FileNotFoundError(f"{uri}: neither models:/NAME/VERSION, runs:/RUN/PATH, an MLflow model folder nor an estimator folder")
    try:
        with mlflow_store(tracking_uri):
            model = mlflow.pyfunc.load_model(str(local) if local.is_dir() else uri)
    except EstimatorFormatError as error:  # it names the downloaded artifact folder: say which model that was
        raise EstimatorFormatError(f"{uri}: {error}") from error
    except Exception as error:
        if not _imports_the_old_module(error):
            raise
        raise EstimatorFormatError(
            f"{uri}: logged by an older mvvbench (its model file imports {_OLD_MODULE}, estimator format 1,"
            " without a kind); re-log it: rerun its Table 2 sweep with tracking.log_models=paper_split or all"
            " (the cells reuse their cached stages)"
        ) from error
    wrapped = model.unwrap_python_model()
    if not isinstance(wrapped, EstimatorModel):
        raise ValueError(f"{uri}: an MLflow model, but not an mvvbench estimator ({type(wrapped).__name__})")
    return wrapped.estimator


# Where estimator format 1 kept the pyfunc wrapper: the model file logged with it imports it.
_OLD_MODULE = "mvvbench.estimate.model"


def _imports_the_old_module(error: BaseException | None) -> bool:
    """``error`` (MLflow wraps it) comes of a logged model file importing ``_OLD_MODULE``."""
    seen: set[int] = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, ModuleNotFoundError) and error.name == _OLD_MODULE:
            return True
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return False


@contextmanager
def mlflow_store(tracking_uri: str | None, *, experiment_id: str | None = None) -> Iterator[None]:
    """MLflow's fluent API (tracking and registry) on ``tracking_uri`` (None: as it is) and, for
    logged models, ``experiment_id``, with no artifact progress bars; all restored afterwards.

    Restored as they were, not as MLflow resolves them: ``set_tracking_uri``/``set_registry_uri``
    also export ``MLFLOW_TRACKING_URI``/``MLFLOW_REGISTRY_URI``, and setting a resolved default
    back would pin it for the rest of the process (a later cell's ``${oc.env:MLFLOW_TRACKING_URI}``
    would read it).
    """
    from mlflow.tracking._model_registry import utils as registry_utils
    from mlflow.tracking._tracking_service import utils as tracking_utils

    environment = {"MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR": "false"}
    if experiment_id is not None:
        environment["MLFLOW_EXPERIMENT_ID"] = experiment_id  # where Model.log creates the logged model
    saved_env = {k: os.environ.get(k) for k in (*environment, "MLFLOW_TRACKING_URI", "MLFLOW_REGISTRY_URI")}
    saved = tracking_utils._tracking_uri, registry_utils._registry_uri
    os.environ.update(environment)
    try:
        if tracking_uri is not None:
            mlflow.set_tracking_uri(tracking_uri)
            mlflow.set_registry_uri(tracking_uri)
        yield
    finally:
        if tracking_utils._tracking_uri != saved[0]:
            mlflow.set_tracking_uri(saved[0])  # also resets the tracer provider, as MLflow does
        registry_utils._registry_uri = saved[1]
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def log_estimator(
    estimator: Estimator,
    *,
    tracking_uri: str,
    run_id: str,
    registered_model_name: str | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> tuple[Any, str | None]:
    """Log ``estimator`` as the pyfunc model ``estimator`` of run ``run_id`` and register it under
    ``registered_model_name`` (if given); returns MLflow's ModelInfo and the registered version."""
    import mlflow
    from mlflow.models import Model

    client = mlflow.MlflowClient(tracking_uri, registry_uri=tracking_uri)
    experiment_id = client.get_run(run_id).info.experiment_id
    with tempfile.TemporaryDirectory() as tmp, mlflow_store(tracking_uri, experiment_id=experiment_id), warnings.catch_warnings():
        # MLflow's advice to pass an input example: one would be a capture path, run at logging time.
        warnings.filterwarnings("ignore", message=".*input example was not provided", category=UserWarning)
        folder = estimator.save(Path(tmp) / "estimator")
        info = Model.log(
            artifact_path=None,
            name=MODEL_NAME,
            flavor=mlflow.pyfunc,
            run_id=run_id,
            python_model=str(MODEL_CODE),
            artifacts={ARTIFACT_KEY: str(folder)},
            signature=signature(),
            pip_requirements=list(REQUIREMENTS),
            metadata={"mvvbench_method": estimator.method, "mvvbench_kind": estimator.kind, **(metadata or {})},
        )
        if registered_model_name is None:
            return info, None
        # Inside the store's context: the registry resolves the models:/ source through it.
        return info, str(register(client, registered_model_name, info, run_id, estimator).version)


def register(client: Any, name: str, info: Any, run_id: str, estimator: Estimator) -> Any:
    """A new version of registered model ``name`` (created if absent) for the logged model ``info``."""
    from mlflow.exceptions import MlflowException

    table, row = estimator.info.get("table", "table2"), estimator.info.get("row", estimator.method)
    try:
        client.create_registered_model(
            name,
            description=f"mvvbench {table} {row} estimator (fc {estimator.info.get('fc')},"
            f" dynamic threshold {estimator.info.get('dynthresh')}): `mvvbench estimate"
            f" CAPTURE model=models:/{name}/VERSION output=estimates.mcap`",
        )
    except MlflowException as error:
        # Registered already (by an earlier cell, or by a cell running beside this one).
        if error.error_code not in ("RESOURCE_ALREADY_EXISTS", "ALREADY_EXISTS"):
            raise
    tags = {k: str(v) for k, v in estimator.info.items() if k in ("table", "row", "fc", "dynthresh", "test_sequences")}
    return client.create_model_version(
        name, source=f"models:/{info.model_id}", run_id=run_id, tags=tags, model_id=info.model_id, await_creation_for=0
    )
