"""Calibration of the acquisition's neck fraction on subjects and a motion that the
acquisition benchmarks do not use (``bench/acquisition_sweep.py`` evaluates the five presets
walking). Nine variants of the presets, every segment length and girth scaled by 0.92, 1.0
or 1.08 with the other clothing, carved turning in place at 10 Hz (6 cameras, 25 mm voxels):
the height of the neck cut (where the head voxels meet the body) above the floor less the
true torso + thigh + calf, as a fraction of the measured height. Run:

    PYTHONPATH=python python bench/calibrate_acquisition.py [--frames 6]
"""

import argparse
import dataclasses

import numpy as np

import voxmocap
import voxmocap.synth as synth
from voxmocap.acquisition import height_measurement, localize
from voxmocap.labeling import make_grid
from voxmocap.synth.subjects import PRESETS

VOLUME = ((-2500.0, -2500.0, 0.0), (2500.0, 2500.0, 2300.0))
VARIANTS = (("child", 1.08), ("small_female", 0.92), ("small_female", 1.08),
            ("adult_female", 0.92), ("adult_female", 1.0), ("adult_male", 0.92),
            ("adult_male", 1.08), ("tall_male", 0.92), ("tall_male", 1.0))  # fmt: skip


def variant(name: str, scale: float):
    spec = PRESETS[name]
    sizes = {f.name: getattr(spec, f.name) * scale for f in dataclasses.fields(spec)
             if isinstance(getattr(spec, f.name), (int, float))}  # fmt: skip
    clothing = "tight" if spec.clothing == "loose" else "loose"
    return dataclasses.replace(spec, name=f"{name}x{scale}", clothing=clothing, **sizes)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=6)
    args = ap.parse_args()
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 25.0, VOLUME)
    fractions = []
    for name, scale in VARIANTS:
        sm = synth.SubjectModel(variant(name, scale))
        d = sm.dimensions
        truth = d["torso"]["length"] + d["thigh_l"]["length"] + d["calf_l"]["length"]
        mo = synth.make_motion("turn", sm, fps=10.0, frames=args.frames, seed=5)
        fr = []
        for f in range(mo.n_frames):
            vox = carver.carve(renderer.masks(sm.primitives(mo, f)))
            est = localize(vox)
            if not est.ok:
                continue
            above_cut, height = height_measurement(make_grid(vox), est.labels, 0.0)
            fr.append((above_cut - truth) / height)
        fractions += fr
        print(f"{sm.spec.name:18s} {np.mean(fr):.4f} ({len(fr)} frames)")
    print(
        f"neck_fraction = {np.mean(fractions):.4f} (sd {np.std(fractions):.4f}, "
        f"{len(fractions)} frames)"
    )


if __name__ == "__main__":
    main()
