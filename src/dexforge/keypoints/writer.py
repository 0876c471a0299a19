"""Writes keypoint programs for a :class:`~dexforge.keypoints.grammar.Goal` from the current keypoints.

The program computes every moving keypoint's target from keypoints of stationary objects (never constants
for positions): the mover's centre is the midpoint of its widest keypoint pair, its half-extents come from
its own keypoints, the reference's surface height and centre from the reference's keypoints. Rotations
(``upright``, ``flipped``) are written as a numeric 3x3 matrix applied to the offsets about the centre.
"""

from __future__ import annotations

import numpy as np

from dexforge.keypoints.grammar import Goal

GAP = 0.02
"""Clearance between objects placed side by side (m)."""
CLEAR = 0.005
"""Height above a support surface a placed object is released at (m)."""
FLAT = 0.2
"""``upright``: |cos| between the longest axis and +z under which the object counts as lying; the rotation
sense is then fixed by the world frame (the -y end rises) instead of by which end happens to sit higher."""


def _fmt(ids) -> str:
    return "[" + ", ".join(f'"{i}"' for i in ids) + "]"


def _widest_pair(kp: dict[str, np.ndarray], ids: list[str]) -> tuple[str, str]:
    best, pair = -1.0, (ids[0], ids[0])
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            d = float(np.linalg.norm(kp[ids[a]] - kp[ids[b]]))
            if d > best:
                best, pair = d, (ids[a], ids[b])
    return pair


def _rotation(goal: Goal, kp: dict[str, np.ndarray], ids: list[str]) -> np.ndarray:
    R = np.eye(3)
    a, b = _widest_pair(kp, ids)
    u = kp[b] - kp[a]
    u = u / max(np.linalg.norm(u), 1e-9)
    if "upright" in goal.modifiers:  # the longest axis becomes vertical (minimal rotation)
        z = np.array([0.0, 0.0, 1.0])
        if u @ z < -FLAT or (abs(u @ z) <= FLAT and u[1] > 0):
            u = -u  # the end that rises: the upper one; of a lying object, the one on the -y side
        w = np.cross(u, z)
        s, c = np.linalg.norm(w), float(u @ z)
        if s > 1e-9:
            k = w / s
            K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            R = np.eye(3) + s * K + (1 - c) * K @ K
    if "flipped" in goal.modifiers:  # half turn about the longest horizontal axis
        h = np.array([u[0], u[1], 0.0])
        h = h / max(np.linalg.norm(h), 1e-9)
        R = (2 * np.outer(h, h) - np.eye(3)) @ R
    return R


def surface_ids(kp: dict[str, np.ndarray], ids: list[str]) -> list[str]:
    """The reference keypoints on its main upward surface (within 1.5 cm of their median height)."""
    z = np.median([kp[i][2] for i in ids])
    return [i for i in ids if abs(kp[i][2] - z) < 0.015]


def write_program(goal: Goal, kp: dict[str, np.ndarray], owners: dict[str, str], *, plan: list[str],
                  history: str, beside: str | None = None, beside_sign: float = -1.0) -> str:
    """Python source of ``get_interaction_data`` for ``goal`` (see the module docstring).

    ``beside``: on a shared surface, the object this mover goes next to (``beside_sign`` = +1 left of it,
    -1 right of it); None centres the mover on the reference.
    """
    of = {}
    for i, o in owners.items():
        of.setdefault(o, []).append(i)
    ids = of[goal.mover]
    a, b = _widest_pair(kp, ids)
    R = _rotation(goal, kp, ids)
    L = ["def get_interaction_data(keypoint_coordinates):", '    """',
         f"    Plan so far: {history or 'nothing yet'}",
         f"    Current plan: {'; '.join(plan)}", f"    This stage: {goal.describe()}", '    """',
         "    done = False", "    if done:", "        return None",
         f'    object_to_interact = "{goal.mover}"', f"    keypoint_indices_to_interact = {_fmt(ids)}",
         f"    grasp_mode = {bool(goal.grasp)}", "    kp = keypoint_coordinates",
         "    moving = np.array([kp[i] for i in keypoint_indices_to_interact])",
         f'    centre = (kp["{a}"] + kp["{b}"]) / 2.0',
         "    base = centre[2] - np.abs(moving - centre).max(axis=0)[2]  # the surface it stands on now",
         "    R = np.array(" + np.array2string(R, precision=6, separator=", ", suppress_small=True).replace("\n", "")
         + ")", "    offsets = (moving - centre) @ R.T", "    half = np.abs(offsets).max(axis=0)"]
    rel = goal.relation
    if goal.reference is not None:
        rids = of[goal.reference]
        if rel in ("on", "in"):
            rids = surface_ids(kp, rids)
        L.append(f"    ref = np.array([kp[i] for i in {_fmt(rids)}])")
        if rel not in ("on", "in", "at_edge"):
            c, d = _widest_pair(kp, rids)
            L += [f'    rcen = (kp["{c}"] + kp["{d}"]) / 2.0', "    rhalf = np.abs(ref - rcen).max(axis=0)"]
    if rel in ("on", "in"):
        y = "ref[:, 1].mean()"
        if beside is not None:
            bids = of[beside]
            c, d = _widest_pair(kp, bids)
            L += [f"    other = np.array([kp[i] for i in {_fmt(bids)}])", f'    ocen = (kp["{c}"] + kp["{d}"]) / 2.0',
                  "    ohalf = np.abs(other - ocen).max(axis=0)"]
            y = f"ocen[1] + {beside_sign:+.0f} * (ohalf[1] + half[1] + {GAP})"
        L.append(f"    goal = np.array([ref[:, 0].mean(), {y}, np.median(ref[:, 2]) + half[2] + {CLEAR}])")
    elif rel in ("left_of", "right_of", "next_to"):
        s = {"left_of": "1.0", "right_of": "-1.0"}.get(rel, "np.sign(centre[1] - rcen[1]) or 1.0")
        L.append(f"    goal = np.array([rcen[0], rcen[1] + ({s}) * (rhalf[1] + half[1] + {GAP}), base + half[2]])")
    elif rel in ("in_front_of", "behind"):
        s = "-1.0" if rel == "in_front_of" else "1.0"
        L.append(f"    goal = np.array([rcen[0] + ({s}) * (rhalf[0] + half[0] + {GAP}), rcen[1], base + half[2]])")
    elif rel == "aligned_with":
        L.append("    goal = np.array([rcen[0], centre[1], base + half[2]])")
    elif rel == "at_edge":
        L.append("    goal = np.array([ref[:, 0].max() - half[0], centre[1], base + half[2]])")
    else:  # in place: only the orientation changes
        L.append(f"    goal = np.array([centre[0], centre[1], base + half[2] + {CLEAR}])")
    L += ["    for i, off in zip(keypoint_indices_to_interact, offsets):", "        kp[i] = goal + off",
          "    return object_to_interact, keypoint_indices_to_interact, grasp_mode, kp"]
    return "\n".join(L) + "\n"


DONE_PROGRAM = '''def get_interaction_data(keypoint_coordinates):
    """
    Plan so far: {history}
    Current plan: {plan}
    This stage: none, every stage of the plan holds in the current image.
    """
    done = True
    if done:
        return None
'''
