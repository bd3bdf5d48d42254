"""Acquirer over the five studio subject presets on carved frames (6 cameras, 640x480, 25 mm
voxels, procedural walk at 10 Hz): first usable frame, frames to acquisition, Bayesian-network
convergence, the Sec. 7.3 orientation decision, the acquired lengths against the subject's
true dimensions (groundtruth/body.json), the pose error and the voxel labels at the end. Run:

    PYTHONPATH=python python bench/acquisition_sweep.py [--frames 16] [--seed 2]
"""

import argparse

import numpy as np
from scipy.spatial.transform import Rotation

import voxmocap
import voxmocap.synth as synth
from voxmocap.acquisition import Acquirer

PARTS = {"torso": "torso", "thigh": "thigh_l", "calf": "calf_l", "upper_arm": "upper_arm_l",
         "lower_arm": "lower_arm_l"}  # fmt: skip
VOLUME = ((-2500.0, -2500.0, 0.0), (2500.0, 2500.0, 2300.0))


def carved_frames(subject: str, motion: str, frames: int, seed: int, cams, renderer, carver):
    """(subject model, motion, [(VoxelSet, true part per voxel)])."""
    sm = synth.SubjectModel(subject)
    mo = synth.make_motion(motion, sm, fps=10.0, frames=frames, seed=seed)
    out = []
    for f in range(mo.n_frames):
        prims = sm.primitives(mo, f)
        vox = carver.carve(renderer.masks(prims))
        out.append((vox, synth.label_points(prims, sm.surface.part, vox.centers)))
    return sm, mo, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--motion", default="walk")
    args = ap.parse_args()
    cams = synth.default_rig(6)
    renderer = synth.Renderer(cams)
    carver = voxmocap.Carver(cams, 25.0, VOLUME)
    errors, right, conv_frames = [], 0, []
    for subject in synth.SUBJECTS:
        sm, mo, frames = carved_frames(subject, args.motion, args.frames, args.seed, cams,
                                       renderer, carver)  # fmt: skip
        acq = Acquirer()
        first = None
        for f in range(len(frames)):
            r = acq.process(frames[f][0])
            if first is None and r.status != "not_acquired":
                first = f
            if r.done:
                break
        conv = [i + 1 for i, h in enumerate(acq.network.history) if h.converged]
        conv_frames.append(conv[0] if conv else np.inf)
        err = {k: r.lengths[k] - sm.dimensions[p]["length"] for k, p in PARTS.items()}
        errors += [abs(v) for v in err.values()]
        R = Rotation.from_rotvec(r.state[3:6] * r.state[6]).as_matrix()
        Rt = Rotation.from_rotvec(mo.states[f][3:6] * mo.states[f][6]).as_matrix()
        ok = bool(R[:, 0] @ Rt[:, 0] > 0)
        right += ok
        pts = np.linalg.norm(r.model.points(r.state) - mo.points[f], axis=1).mean()
        lab = r.labels
        acc = float((lab.labels == frames[f][1]).mean()) if hasattr(lab, "counts") else np.nan
        print(f"{subject:13s} {r.status} at frame {f} (first usable {first}), BN converged after "
              f"{conv[0] if conv else '-'} updates, orientation {'right' if ok else 'WRONG'}, "
              f"point error {pts:.0f} mm, labels {acc:.1%}, length errors "
              + ", ".join(f"{k} {v:+.0f}" for k, v in err.items()))  # fmt: skip
    print(f"mean |length error| {np.mean(errors):.0f} mm, max {np.max(errors):.0f} mm; "
          f"orientation right {right}/{len(synth.SUBJECTS)}; BN converged within 5 updates "
          f"{sum(c <= 5 for c in conv_frames)}/{len(conv_frames)}")  # fmt: skip


if __name__ == "__main__":
    main()
