"""Synthetic subjects: anthropometric presets, their skeleton and their body surface.

The five presets span the people of Sec. 8 (Figs. 18-19: heights 1295, 1619, 1651, 1816 and
1879 mm, a nine-year-old girl to a tall man). Each preset lists its own segment lengths and
girths in mm (from adult and child anthropometric tables), so proportions differ between
subjects: the child has a larger head and shorter legs relative to her height, the women wider
hips and narrower shoulders than the men.

The surface is deliberately not the tracker's model (one ellipsoid torso, one ellipsoid head,
cylinders): a torso of three ellipsoids on separate spine segments plus a shoulder girdle, a
neck, tapered limbs (round cones: the convex hull of two spheres), hands and feet, and an
option for loose clothing. Everything is defined in the body frame of the reference
configuration (Sec. 5.2: arms straight out to the sides, legs hanging, torso centroid at the
origin, x forward, y to the subject's left, z up) and attached to one *segment*; a pose moves
each segment rigidly (see ``voxmocap.synth.skeleton``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .._core import PRIMITIVE_COLS

# Rigid segments of the synthetic skeleton, parents first. The torso is split along the spine
# (pelvis, abdomen, chest) so that captured motion bends it; the tracker's torso is rigid.
SEGMENTS = (
    "pelvis", "abdomen", "chest", "neck", "head",
    "upper_arm_l", "lower_arm_l", "hand_l", "upper_arm_r", "lower_arm_r", "hand_r",
    "thigh_l", "calf_l", "foot_l", "thigh_r", "calf_r", "foot_r",
)  # fmt: skip
SEGMENT_PARENT = {
    "pelvis": None, "abdomen": "pelvis", "chest": "abdomen", "neck": "chest", "head": "neck",
    "upper_arm_l": "chest", "lower_arm_l": "upper_arm_l", "hand_l": "lower_arm_l",
    "upper_arm_r": "chest", "lower_arm_r": "upper_arm_r", "hand_r": "lower_arm_r",
    "thigh_l": "pelvis", "calf_l": "thigh_l", "foot_l": "calf_l",
    "thigh_r": "pelvis", "calf_r": "thigh_r", "foot_r": "calf_r",
}  # fmt: skip
# The tracker's part (Fig. 17 numbering) that each segment belongs to, for voxel labels.
SEGMENT_PART = {
    "pelvis": 0, "abdomen": 0, "chest": 0, "neck": 1, "head": 1,
    "upper_arm_l": 2, "upper_arm_r": 3, "thigh_l": 4, "thigh_r": 5,
    "lower_arm_l": 6, "hand_l": 6, "lower_arm_r": 7, "hand_r": 7,
    "calf_l": 8, "foot_l": 8, "calf_r": 9, "foot_r": 9,
}  # fmt: skip


@dataclass(frozen=True)
class SubjectSpec:
    """Anthropometric description of a synthetic subject (all lengths in mm).

    Heights of the body's levels follow from the segment lengths: floor, ankle
    (``ankle_height``), knee (+ ``shin_length``), hip joint (+ ``thigh_length``), neck base
    (+ ``torso_length``) and vertex (+ ``head_height``, which includes the neck). The
    shoulder and hip joints sit where the tracker's model puts them for the subject's torso
    (Sec. 5.2), see :func:`reference_skeleton`.
    """

    name: str
    description: str
    ankle_height: float
    shin_length: float  # knee to ankle joint
    thigh_length: float  # hip joint to knee
    torso_length: float  # hip-joint level to the base of the neck (C7)
    head_height: float  # neck base to vertex
    shoulder_half_width: float  # body midline to the shoulder joint
    chest_width: float
    chest_depth: float
    waist_width: float
    waist_depth: float
    pelvis_width: float
    pelvis_depth: float
    neck_radius: float
    head_width: float
    head_depth: float
    upper_arm_length: float
    upper_arm_radius: float  # at the shoulder
    elbow_radius: float
    forearm_length: float  # elbow to wrist
    wrist_radius: float
    hand_length: float  # wrist to fingertip
    hand_width: float
    thigh_radius: float  # at the top of the thigh
    knee_radius: float
    calf_radius: float  # widest, a third of the way down the shin
    ankle_radius: float
    foot_length: float
    foot_width: float
    clothing: str = "tight"  # or "loose": wide shirt and trousers around the body
    colors: dict = field(default_factory=dict)

    @property
    def height(self) -> float:
        """Stature in mm (floor to vertex)."""
        return (
            self.ankle_height
            + self.shin_length
            + self.thigh_length
            + self.torso_length
            + self.head_height
        )


_ADULT_MALE = SubjectSpec(
    name="adult_male",
    description="adult man, 1816 mm (Andrew, Sec. 8)",
    ankle_height=78, shin_length=432, thigh_length=452, torso_length=566, head_height=288,
    shoulder_half_width=182,
    chest_width=330, chest_depth=235, waist_width=290, waist_depth=205,
    pelvis_width=345, pelvis_depth=225, neck_radius=58, head_width=155, head_depth=198,
    upper_arm_length=330, upper_arm_radius=52, elbow_radius=38, forearm_length=270,
    wrist_radius=28, hand_length=192, hand_width=88,
    thigh_radius=88, knee_radius=55, calf_radius=58, ankle_radius=36,
    foot_length=268, foot_width=100,
    colors={"shirt": (52, 84, 150), "trousers": (60, 60, 66), "skin": (205, 160, 130),
            "hair": (60, 40, 30), "shoes": (30, 30, 30)},
)  # fmt: skip

PRESETS: dict[str, SubjectSpec] = {
    "child": SubjectSpec(
        name="child",
        description="nine-year-old girl, 1295 mm (Aditi, Sec. 8)",
        ankle_height=55, shin_length=300, thigh_length=305, torso_length=395, head_height=240,
        shoulder_half_width=128,
        chest_width=225, chest_depth=160, waist_width=205, waist_depth=150,
        pelvis_width=240, pelvis_depth=165, neck_radius=40, head_width=140, head_depth=178,
        upper_arm_length=232, upper_arm_radius=36, elbow_radius=26, forearm_length=190,
        wrist_radius=20, hand_length=140, hand_width=64,
        thigh_radius=60, knee_radius=38, calf_radius=40, ankle_radius=25,
        foot_length=200, foot_width=76,
        colors={"shirt": (200, 60, 90), "trousers": (70, 90, 160), "skin": (220, 175, 145),
                "hair": (40, 25, 20), "shoes": (230, 230, 230)},
    ),
    "small_female": SubjectSpec(
        name="small_female",
        description="small adult woman, 1619 mm (Natalie, Sec. 8)",
        ankle_height=68, shin_length=380, thigh_length=396, torso_length=510, head_height=265,
        shoulder_half_width=155,
        chest_width=285, chest_depth=225, waist_width=245, waist_depth=180,
        pelvis_width=340, pelvis_depth=220, neck_radius=47, head_width=145, head_depth=186,
        upper_arm_length=292, upper_arm_radius=45, elbow_radius=33, forearm_length=232,
        wrist_radius=24, hand_length=172, hand_width=76,
        thigh_radius=86, knee_radius=50, calf_radius=52, ankle_radius=31,
        foot_length=236, foot_width=88,
        colors={"shirt": (90, 150, 90), "trousers": (40, 40, 70), "skin": (225, 185, 160),
                "hair": (120, 80, 40), "shoes": (80, 40, 30)},
    ),
    "adult_female": SubjectSpec(
        name="adult_female",
        description="adult woman, 1651 mm (Ivana, Sec. 8), loose clothing",
        ankle_height=70, shin_length=392, thigh_length=410, torso_length=508, head_height=271,
        shoulder_half_width=160,
        chest_width=290, chest_depth=230, waist_width=250, waist_depth=185,
        pelvis_width=350, pelvis_depth=225, neck_radius=48, head_width=147, head_depth=188,
        upper_arm_length=300, upper_arm_radius=46, elbow_radius=34, forearm_length=238,
        wrist_radius=25, hand_length=176, hand_width=78,
        thigh_radius=88, knee_radius=52, calf_radius=53, ankle_radius=32,
        foot_length=240, foot_width=90,
        clothing="loose",
        colors={"shirt": (180, 150, 60), "trousers": (110, 60, 40), "skin": (190, 140, 110),
                "hair": (25, 20, 20), "shoes": (50, 30, 20)},
    ),
    "adult_male": _ADULT_MALE,
    "tall_male": SubjectSpec(
        name="tall_male",
        description="tall, slim man, 1879 mm (Brett, Sec. 8)",
        ankle_height=82, shin_length=462, thigh_length=478, torso_length=567, head_height=290,
        shoulder_half_width=188,
        chest_width=320, chest_depth=225, waist_width=275, waist_depth=195,
        pelvis_width=340, pelvis_depth=220, neck_radius=56, head_width=152, head_depth=200,
        upper_arm_length=350, upper_arm_radius=50, elbow_radius=37, forearm_length=288,
        wrist_radius=28, hand_length=200, hand_width=90,
        thigh_radius=84, knee_radius=54, calf_radius=56, ankle_radius=35,
        foot_length=282, foot_width=102,
        colors={"shirt": (200, 200, 205), "trousers": (30, 50, 90), "skin": (210, 165, 135),
                "hair": (150, 110, 60), "shoes": (90, 60, 40)},
    ),
}  # fmt: skip

SUBJECTS: tuple[str, ...] = tuple(PRESETS)


def get_subject(subject: str | SubjectSpec) -> SubjectSpec:
    """The preset called ``subject`` (one of ``SUBJECTS``), or ``subject`` itself."""
    if isinstance(subject, SubjectSpec):
        return subject
    if subject not in PRESETS:
        raise ValueError(f"subject: unknown preset {subject!r}; expected one of {SUBJECTS}")
    return PRESETS[subject]


def with_clothing(spec: SubjectSpec, clothing: str) -> SubjectSpec:
    """A copy of ``spec`` wearing ``clothing`` ("tight" or "loose")."""
    if clothing not in ("tight", "loose"):
        raise ValueError(f"clothing: expected 'tight' or 'loose', got {clothing!r}")
    return replace(spec, clothing=clothing)


# --- The tracker's view of the subject -----------------------------------------------------

# The fingertip and foot measurement points sit a little inside the hand's and foot's surface
# so that they are inside every silhouette; the tracker's lower arm and calf end there.
_TIP_INSET = 12.0


def tracker_dimensions(spec: SubjectSpec) -> dict:
    """The subject's true part sizes in the tracker's terms (CONTRACTS "Body dimensions").

    Returns
    -------
    dict
        part -> {"length", "width", "depth"} for the torso (z, y, x extents, mm) and
        {"length", "radius"} for the other nine parts. Lengths run joint to joint (lower arm:
        elbow to fingertips; calf: knee to the sole under the ankle; head: neck base to the
        vertex); radii are the mean of the part's girth radii along its length.
    """
    s = spec
    calf_len = s.shin_length + s.ankle_height - _TIP_INSET
    lower_arm_len = s.forearm_length + s.hand_length - _TIP_INSET
    dims = {
        # The model places the shoulders at the torso's half width (Sec. 5.2), so the width
        # that puts them on the subject's shoulder joints is the true one in its terms.
        "torso": {
            "length": s.torso_length,
            "width": 2.0 * s.shoulder_half_width,
            "depth": float(np.mean([s.chest_depth, s.waist_depth, s.pelvis_depth])),
        },
        "head": {"length": s.head_height, "radius": 0.25 * (s.head_width + s.head_depth)},
    }
    for side in "lr":
        dims[f"upper_arm_{side}"] = {
            "length": s.upper_arm_length,
            "radius": 0.5 * (s.upper_arm_radius + s.elbow_radius),
        }
        dims[f"thigh_{side}"] = {
            "length": s.thigh_length,
            "radius": 0.5 * (s.thigh_radius + s.knee_radius),
        }
        dims[f"lower_arm_{side}"] = {
            "length": lower_arm_len,
            "radius": (s.elbow_radius + s.wrist_radius + 0.5 * s.hand_width * 0.5) / 3.0,
        }
        dims[f"calf_{side}"] = {
            "length": calf_len,
            "radius": (s.knee_radius + s.calf_radius + s.ankle_radius) / 3.0,
        }
    order = (
        "torso", "head", "upper_arm_l", "upper_arm_r", "thigh_l", "thigh_r",
        "lower_arm_l", "lower_arm_r", "calf_l", "calf_r",
    )  # fmt: skip
    return {k: {n: float(v) for n, v in dims[k].items()} for k in order}


# --- Reference skeleton (body frame, reference configuration) --------------------------------

# Joint placement coefficients of the tracker's model (voxmocap.body, Sec. 5.2); a test checks
# that they agree with BodyModel.joint_positions().
D_S, D_SZ, D_H = 1.0, 0.9, 0.5


@dataclass(frozen=True)
class Skeleton:
    """Pivot of every segment and the 23 measurement points in the reference configuration.

    Attributes
    ----------
    pivots : dict segment -> (3,) mm, body frame (torso centroid at the origin)
    points : (23, 3) float64, mm, body frame, Table 2 order (``POINT_NAMES``)
    point_segment : tuple of 23 segment names the points move with
    floor_z : float, z of the floor below the reference body (mm, body frame)
    """

    pivots: dict
    points: np.ndarray
    point_segment: tuple
    floor_z: float


POINT_NAMES = (
    "torso", "head", "upper_arm_l", "upper_arm_r", "thigh_l", "thigh_r",
    "lower_arm_l", "lower_arm_r", "calf_l", "calf_r", "neck", "shoulder_l", "shoulder_r",
    "hip_l", "hip_r", "elbow_l", "elbow_r", "fingertips_l", "fingertips_r",
    "knee_l", "knee_r", "foot_l", "foot_r",
)  # fmt: skip


def reference_skeleton(spec: SubjectSpec, dims: dict | None = None) -> Skeleton:
    """Segment pivots and measurement points of ``spec`` in the reference configuration.

    The joints are placed by the tracker model's rules for the subject's true dimensions
    (Sec. 5.2; ``voxmocap.body``): torso centroid at the origin, neck at [0, 0, λ2], shoulders
    at [0, ±d_S λ1, d_Sz λ2], hips at [0, ±d_H λ1, -λ2] (λ = half the torso's depth, width,
    length), so that motions written in the tracker's state pose this skeleton exactly.
    """
    s = spec
    d = dims or tracker_dimensions(spec)
    lam = 0.5 * np.array([d["torso"]["depth"], d["torso"]["width"], d["torso"]["length"]])
    hz = -lam[2]  # hip joint level
    nz = lam[2]  # neck base
    piv = {
        "pelvis": np.array([0.0, 0.0, hz]),
        "abdomen": np.array([0.0, 0.0, hz + 0.3 * s.torso_length]),
        "chest": np.array([0.0, 0.0, hz + 0.6 * s.torso_length]),
        "neck": np.array([0.0, 0.0, nz]),
        "head": np.array([0.0, 0.0, nz + 0.3 * s.head_height]),
    }
    for side, sg in (("l", 1.0), ("r", -1.0)):
        sh = np.array([0.0, sg * D_S * lam[1], D_SZ * lam[2]])
        piv[f"upper_arm_{side}"] = sh
        piv[f"lower_arm_{side}"] = sh + [0, sg * s.upper_arm_length, 0]
        piv[f"hand_{side}"] = sh + [0, sg * (s.upper_arm_length + s.forearm_length), 0]
        hip = np.array([0.0, sg * D_H * lam[1], hz])
        piv[f"thigh_{side}"] = hip
        piv[f"calf_{side}"] = hip + [0, 0, -s.thigh_length]
        piv[f"foot_{side}"] = hip + [0, 0, -s.thigh_length - s.shin_length]
    pts, seg = {}, {}

    def put(name, p, segment):
        pts[name] = np.asarray(p, float)
        seg[name] = segment

    put("torso", [0.0, 0.0, 0.0], "abdomen")
    put("neck", piv["neck"], "chest")
    put("head", piv["neck"] + [0, 0, 0.5 * d["head"]["length"]], "head")
    for side, sg in (("l", 1.0), ("r", -1.0)):
        sh, el = piv[f"upper_arm_{side}"], piv[f"lower_arm_{side}"]
        tip = el + [0, sg * d[f"lower_arm_{side}"]["length"], 0]
        hip, kn = piv[f"thigh_{side}"], piv[f"calf_{side}"]
        foot = kn + [0, 0, -d[f"calf_{side}"]["length"]]
        put(f"shoulder_{side}", sh, "chest")
        put(f"elbow_{side}", el, f"lower_arm_{side}")
        put(f"fingertips_{side}", tip, f"hand_{side}")
        put(f"upper_arm_{side}", 0.5 * (sh + el), f"upper_arm_{side}")
        put(f"lower_arm_{side}", 0.5 * (el + tip), f"lower_arm_{side}")
        put(f"hip_{side}", hip, "pelvis")
        put(f"knee_{side}", kn, f"calf_{side}")
        put(f"foot_{side}", foot, f"foot_{side}")
        put(f"thigh_{side}", 0.5 * (hip + kn), f"thigh_{side}")
        put(f"calf_{side}", 0.5 * (kn + foot), f"calf_{side}")
    points = np.array([pts[n] for n in POINT_NAMES])
    floor_z = hz - s.thigh_length - s.shin_length - s.ankle_height
    return Skeleton(piv, points, tuple(seg[n] for n in POINT_NAMES), floor_z)


# --- Surface ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Surface:
    """The subject's body surface in the reference configuration (body frame).

    Attributes
    ----------
    rows : (P, PRIMITIVE_COLS) float64, primitives as the C++ ray caster reads them
    segment : tuple of P segment names (what moves each primitive)
    part : (P,) int, tracker part (Fig. 17) of each primitive, for voxel labels
    material : tuple of P names ("skin", "shirt", "trousers", "hair", "shoes")
    """

    rows: np.ndarray
    segment: tuple
    part: np.ndarray
    material: tuple


def _ellipsoid(center, radii, R=None):
    row = np.zeros(PRIMITIVE_COLS)
    row[0] = 0
    row[1:4] = center
    row[4:7] = radii
    row[9:18] = (np.eye(3) if R is None else np.asarray(R, float)).reshape(9)
    return row


def _cone(a, b, ra, rb):
    row = np.zeros(PRIMITIVE_COLS)
    row[0] = 1
    row[1:4] = a
    row[4:7] = b
    row[7:9] = ra, rb
    return row


def body_surface(spec: SubjectSpec, skeleton: Skeleton | None = None) -> Surface:
    """Primitives of the subject's surface, attached to segments (reference configuration)."""
    s = spec
    sk = skeleton or reference_skeleton(spec)
    piv = sk.pivots
    loose = s.clothing == "loose"
    shirt_pad = 22.0 if loose else 0.0
    trouser_pad = 30.0 if loose else 0.0
    rows, segs, parts, mats = [], [], [], []

    def add(row, segment, material):
        rows.append(row)
        segs.append(segment)
        parts.append(SEGMENT_PART[segment])
        mats.append(material)

    hz, lt = -0.5 * s.torso_length, s.torso_length
    # Torso: pelvis, abdomen and chest ellipsoids overlapping along the spine, a shoulder
    # girdle, and a neck; the pelvis extends below the hip joints (buttocks).
    add(
        _ellipsoid(
            [-8, 0, hz + 0.06 * lt],
            [0.5 * s.pelvis_depth + trouser_pad * 0.5, 0.5 * s.pelvis_width + trouser_pad * 0.5,
             0.24 * lt],
        ),
        "pelvis", "trousers",
    )  # fmt: skip
    add(
        _ellipsoid(
            [0, 0, hz + 0.42 * lt],
            [0.5 * s.waist_depth + shirt_pad, 0.5 * s.waist_width + shirt_pad, 0.24 * lt],
        ),
        "abdomen",
        "shirt",
    )
    add(
        _ellipsoid(
            [6, 0, hz + 0.74 * lt],
            [0.5 * s.chest_depth + shirt_pad, 0.5 * s.chest_width + shirt_pad, 0.24 * lt],
        ),
        "chest",
        "shirt",
    )
    sh_l, sh_r = piv["upper_arm_l"], piv["upper_arm_r"]
    add(
        _cone(sh_l * [1, 0.8, 1], sh_r * [1, 0.8, 1],
              s.upper_arm_radius * 1.05 + shirt_pad, s.upper_arm_radius * 1.05 + shirt_pad),
        "chest", "shirt",
    )  # fmt: skip
    neck = piv["neck"]
    add(_cone(neck - [0, 0, 30], neck + [8, 0, 0.32 * s.head_height], s.neck_radius,
              s.neck_radius * 0.9), "neck", "skin")  # fmt: skip
    head_len = 0.72 * s.head_height
    head_c = neck + [14, 0, s.head_height - 0.5 * head_len]
    add(_ellipsoid(head_c, [0.5 * s.head_depth, 0.5 * s.head_width, 0.5 * head_len]), "head",
        "skin")  # fmt: skip
    add(_ellipsoid(head_c + [-0.12 * s.head_depth, 0, 0.2 * head_len],
                   [0.42 * s.head_depth, 0.5 * s.head_width * 1.03, 0.38 * head_len]),
        "head", "hair")  # fmt: skip
    for side, sg in (("l", 1.0), ("r", -1.0)):
        sh, el, wr = piv[f"upper_arm_{side}"], piv[f"lower_arm_{side}"], piv[f"hand_{side}"]
        y = np.array([0.0, sg, 0.0])
        sleeve = 1.6 * shirt_pad
        add(_cone(sh, el, s.upper_arm_radius + sleeve, s.elbow_radius + sleeve),
            f"upper_arm_{side}", "shirt")  # fmt: skip
        add(_cone(el, wr, s.elbow_radius, s.wrist_radius), f"lower_arm_{side}", "skin")
        # Hand, palm down: long along the arm, flat in z.
        add(
            _ellipsoid(wr + 0.5 * s.hand_length * y,
                       [0.5 * s.hand_width, 0.5 * s.hand_length, 0.3 * s.hand_width]),
            f"hand_{side}", "skin",
        )  # fmt: skip
        hip, kn, an = piv[f"thigh_{side}"], piv[f"calf_{side}"], piv[f"foot_{side}"]
        add(_cone(hip + [0, -sg * 10, 25], kn, s.thigh_radius + trouser_pad,
                  s.knee_radius + trouser_pad), f"thigh_{side}", "trousers")  # fmt: skip
        calf_mid = kn + (an - kn) * 0.33 + [-10, 0, 0]
        flare = 1.6 * trouser_pad
        add(_cone(kn, calf_mid, s.knee_radius + trouser_pad, s.calf_radius + trouser_pad * 1.2),
            f"calf_{side}", "trousers")  # fmt: skip
        add(_cone(calf_mid, an, s.calf_radius + trouser_pad * 1.2, s.ankle_radius + flare),
            f"calf_{side}", "trousers")  # fmt: skip
        # Foot: heel under the ankle to the toes, its sole on the floor.
        fz = sk.floor_z
        heel_r, toe_r = 0.5 * s.ankle_height, 0.3 * s.ankle_height
        add(_cone(an + [-0.22 * s.foot_length + heel_r, 0, fz - an[2] + heel_r],
                  an + [0.78 * s.foot_length - toe_r, sg * 0.1 * s.foot_width, fz - an[2] + toe_r],
                  heel_r, toe_r), f"foot_{side}", "shoes")  # fmt: skip
        add(_ellipsoid(an + [0.2 * s.foot_length, 0, 0.5 * (fz - an[2]) + 5],
                       [0.32 * s.foot_length, 0.45 * s.foot_width, 0.55 * s.ankle_height]),
            f"foot_{side}", "shoes")  # fmt: skip
    return Surface(np.array(rows), tuple(segs), np.array(parts), tuple(mats))
