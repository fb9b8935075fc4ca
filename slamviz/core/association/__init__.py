"""Data association: which landmark each return of a scan came from, when the data does not say
(../shared/ALGORITHMS.md; Neira & Tardos, IEEE T-RA 17(6), 2001; Probabilistic Robotics 10.3).

``gating`` computes every return's squared Mahalanobis distance to every landmark and the chi-square
gates; ``nn`` and ``jcbb`` choose the pairing from them; ``decisions`` holds what was decided and
how it scores against the truth, when the data carries it.
"""

from slamviz.core.association.config import METHODS, AssociationConfig

__all__ = ["METHODS", "AssociationConfig"]
