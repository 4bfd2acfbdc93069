"""Pose estimation with a trained Table 2 method on any capture: ``mvvbench estimate``.

``model`` holds the estimator (front end + CNN1 descriptor + embedding, or CNN2) and its
MLflow pyfunc wrapper; ``writer`` the MCAP and BVH outputs; ``follow`` the live loop over a
capture being written; ``cli`` the command. docs/estimate.md describes them.
"""
