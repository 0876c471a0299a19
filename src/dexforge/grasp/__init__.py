"""Grasp synthesis (CoDex item 2): force-closure metrics (:mod:`.metric`), the hand/object model
(:mod:`.hand`), IK initial samples (:mod:`.init`), one optimization attempt — settle and nlopt
(:mod:`.optimize`), tolerances (:mod:`.config`), the synthesis loop and its result type
(:mod:`.functional`), MuJoCo verification (:mod:`.verify`) and renders (:mod:`.render`).

Entry point: ``synthesize(object_id, p_act, d_act, num=K, seed=...) -> list[FunctionalGrasp]``.
"""

from dexforge.grasp.functional import ALGORITHMS, FunctionalGrasp, GraspConfig, activation_site, synthesize
from dexforge.grasp.metric import ferrari_canny, min_weight_lp, min_weight_metric, primitive_wrenches

__all__ = ["ALGORITHMS", "FunctionalGrasp", "GraspConfig", "activation_site", "ferrari_canny", "min_weight_lp",
           "min_weight_metric", "primitive_wrenches", "synthesize"]
