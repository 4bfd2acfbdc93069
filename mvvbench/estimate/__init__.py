"""Pose estimation with a trained Table 2 method on any capture: ``mvvbench estimate``.

``estimator`` holds the estimator (front end + CNN1 descriptor + embedding, or CNN2) and its
folder on disk; ``mlflow_model`` its MLflow pyfunc wrapper, logging and loading (``pyfunc_model``
is the model file MLflow runs); ``writer`` the MCAP and BVH outputs; ``follow`` the live loop over
a capture being written; ``cli`` the command. docs/estimate.md describes them.
"""
