# One-vs-rest RBF SVMs on scaled inputs (CNN1 descriptors or flattened DFT histograms).
# C and gamma: chosen by grouped inner cross-validation over the training performers (Table 1
# passes them as groups); C and gamma below are used where fit gets no groups. The measurements
# behind the scaling and the grids: docs/protocol.md, "SVM: scaling, C and gamma".
name: svm
description: one-vs-rest RBF SVMs on scaled descriptors or DFT histograms, C and gamma by inner CV over performers
_target_: mvvbench.embeddings.svm.SVMClassifier  # the estimator; the keys below (and num_classes) are its arguments
C: 10.0
gamma: scale                # sklearn's 1 / (n_features * var(X)) of the scaled inputs, or a float
C_grid: [1, 10, 100]        # the C values the inner CV compares (null: C alone)
gamma_scale_grid: [0.25, 1, 4]  # factors of gamma it compares (null: gamma alone)
inner_folds: 3              # GroupKFold folds over the training performers (at most their number)
scaling: floored            # per_feature | global | floored: sqrt(var + variance_floor * mean var) per feature
variance_floor: 0.3         # of floored, a fraction of the mean per-feature variance
seed: 0                     # shuffle of performers into inner folds
