"""Acquirer over the five studio subject presets (walk, 10 Hz): lengths, convergence,
orientation. Exact body voxels (voxmocap.synth.body_voxels). Run:

    PYTHONPATH=python python bench/acquisition_sweep.py
"""

import numpy as np
from scipy.spatial.transform import Rotation

import voxmocap.synth as synth
from voxmocap.acquisition import Acquirer

PARTS = {"torso": "torso", "thigh": "thigh_l", "calf": "calf_l", "upper_arm": "upper_arm_l",
         "lower_arm": "lower_arm_l"}  # fmt: skip


def main(frames: int = 16) -> None:
    errors = []
    for subject in synth.SUBJECTS:
        sm = synth.SubjectModel(subject)
        mo = synth.make_motion("walk", sm, fps=10.0, frames=frames, seed=2)
        acq = Acquirer()
        first = None
        for f in range(frames):
            centers, _ = synth.body_voxels(sm.primitives(mo, f), sm.surface.part)
            r = acq.process((np.round(centers / 25.0).astype(np.int32), np.zeros(3), 25.0))
            if first is None and r.status != "not_acquired":
                first = f
            if r.done:
                break
        conv = [i + 1 for i, h in enumerate(acq.network.history) if h.converged]
        err = {k: r.lengths[k] - sm.dimensions[p]["length"] for k, p in PARTS.items()}
        errors += [abs(v) for v in err.values()]
        R = Rotation.from_rotvec(r.state[3:6] * r.state[6]).as_matrix()
        Rt = Rotation.from_rotvec(mo.states[f][3:6] * mo.states[f][6]).as_matrix()
        pts = np.linalg.norm(r.model.points(r.state) - mo.points[f], axis=1).mean()
        print(f"{subject:13s} {r.status}: first usable frame {first}, {r.frames} frames, "
              f"BN converged after {conv[0] if conv else '-'} updates, orientation "
              f"{'right' if R[:, 0] @ Rt[:, 0] > 0 else 'wrong'}, mean point error {pts:.0f} mm, "
              f"length errors " + ", ".join(f"{k} {v:+.0f}" for k, v in err.items()))  # fmt: skip
    print(f"mean |length error| {np.mean(errors):.0f} mm, max {np.max(errors):.0f} mm")


if __name__ == "__main__":
    main()
