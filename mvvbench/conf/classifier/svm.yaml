# RBF SVM on standardised inputs (CNN1 descriptors or flattened DFT histograms).
name: svm
description: RBF SVM on standardised descriptors or DFT histograms
_target_: mvvbench.embeddings.svm.SVMClassifier  # the estimator; the keys below (and num_classes) are its arguments
C: 10.0
gamma: scale                # sklearn's 1 / (n_features * var(X)) or a float
seed: 0
