"""Motion-file readers, each against a hand-worked example from the format's own documentation.

Reference matrices are built here by hand from each tool's published
formulas (FSL's construct_rotmat_euler/rotmat2euler, SPM's spm_matrix, MNE's
quat_to_rot, XPaceTools' applyToPose) or taken from files the tools wrote
(AFNI 3dvolreg's parameters with its own matrices), never from mrisim or
scipy's Euler conventions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mrisim.errors import MrisimInputError
from mrisim.motion.formats import CsvColumns, guess_format, load_recording, relative_to
from mrisim.motion.formats.recording import axes_matrix

REPO = Path(__file__).resolve().parents[2]
NILEARN_TSV = REPO / "scenarios" / "traces" / "recordings" / "nilearn_desc-confounds_regressors.tsv"


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def inverse(r, d):
    return r.T, -r.T @ d


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- FSL


def fsl_matrix(ax, ay, az):
    """FSL's R = Rx.Ry.Rz with its own elementary matrices (miscmaths.cc), element by element."""
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    return np.array(
        [
            [cy * cz, cy * sz, -sy],
            [sx * sy * cz - cx * sz, sx * sy * sz + cx * cz, sx * cy],
            [cx * sy * cz + sx * sz, cx * sy * sz - sx * cz, cx * cy],
        ]
    )


def test_fsl_par_is_the_inverse_of_mcflirts_matrix_on_las_axes(tmp_path):
    row = [0.01, -0.02, 0.03, 1.0, -2.0, 0.5]
    path = write(
        tmp_path, "prefiltered_func_data_mcf.par", "0 0 0 0 0 0\n" + " ".join(map(str, row))
    )
    assert guess_format(path) == "fsl_par"
    rec = load_recording(path, sample_period_s=2.0, device_axes=["x", "y", "z"])
    np.testing.assert_allclose(rec.t_s, [0.0, 2.0])
    r_c = fsl_matrix(*row[:3])
    # FSL's rotmat2euler recovers the angles from R_c: sy = -R(1,3), sz = R(1,2)/cy, sx = R(2,3)/cy
    cy = np.hypot(r_c[0, 0], r_c[0, 1])
    np.testing.assert_allclose(
        [
            np.arctan2(r_c[1, 2] / cy, r_c[2, 2] / cy),
            np.arcsin(-r_c[0, 2]),
            np.arctan2(r_c[0, 1], r_c[0, 0]),
        ],
        row[:3],
    )
    want_r, want_d = inverse(r_c, np.array(row[3:]))
    np.testing.assert_allclose(rec.rotations[1], want_r, atol=1e-12)
    np.testing.assert_allclose(rec.translations_mm[1], want_d, atol=1e-12)
    # the default axes: FSL's x points left, mrisim's right
    flip = np.diag([-1.0, 1.0, 1.0])
    default = load_recording(path, sample_period_s=2.0)
    np.testing.assert_allclose(default.rotations[1], flip @ want_r @ flip, atol=1e-12)
    np.testing.assert_allclose(default.translations_mm[1], flip @ want_d, atol=1e-12)


# --------------------------------------------------------------------------- SPM


def test_spm_rp_is_the_inverse_of_spm_matrix(tmp_path):
    x, y, z, p, r, w = 0.5, -1.5, 2.0, 0.02, -0.01, 0.03
    path = write(tmp_path, "rp_afunc.txt", f"0 0 0 0 0 0\n{x} {y} {z} {p} {r} {w}\n")
    assert guess_format(path) == "spm_rp"
    rec = load_recording(path, sample_period_s=3.0)
    # spm_matrix.m: R1, R2, R3 exactly as written there
    r1 = np.array([[1, 0, 0], [0, np.cos(p), np.sin(p)], [0, -np.sin(p), np.cos(p)]])
    r2 = np.array([[np.cos(r), 0, np.sin(r)], [0, 1, 0], [-np.sin(r), 0, np.cos(r)]])
    r3 = np.array([[np.cos(w), np.sin(w), 0], [-np.sin(w), np.cos(w), 0], [0, 0, 1]])
    want_r, want_d = inverse(r1 @ r2 @ r3, np.array([x, y, z]))
    np.testing.assert_allclose(rec.rotations[1], want_r, atol=1e-12)
    np.testing.assert_allclose(rec.translations_mm[1], want_d, atol=1e-12)


# --------------------------------------------------------------------------- AFNI

# Rows 1, 43 and 101 of dfile.r01.1D and mat.r01.vr.aff12.1D of afni/qc-demo-repo (3dvolreg
# -1Dfile and -1Dmatrix_save of the same run): roll pitch yaw dS dL dP, and the 3 x 4
# base-to-input DICOM matrix row by row.
AFNI_DFILE = [
    [-0.1273, 0.3399, -0.0781, 0.0698, -0.0304, -0.4020],
    [-0.0855, -0.9689, -0.0404, 0.1183, 0.0070, -0.2545],
    [-0.0717, 0.1205, -0.0599, 0.3457, 0.0329, -0.3102],
]
AFNI_MATRIX = [
    [
        0.999997,
        -0.00222259,
        0.00135017,
        -0.0430633,
        0.00221454,
        0.99998,
        0.00593593,
        0.230154,
        -0.00136334,
        -0.00593292,
        0.999981,
        -0.161146,
    ],
    [
        0.999999,
        -0.00149221,
        0.00072968,
        -0.0506919,
        0.00150433,
        0.999856,
        -0.0169087,
        0.773671,
        -0.000704344,
        0.0169098,
        0.999857,
        0.126814,
    ],
    [
        0.999999,
        -0.00125145,
        0.00104289,
        -0.0829717,
        0.00124926,
        0.999997,
        0.00210491,
        0.250567,
        -0.00104552,
        -0.00210361,
        0.999997,
        -0.380227,
    ],
]


def test_afni_dfile_matches_3dvolregs_own_matrices(tmp_path):
    text = "\n".join(" ".join(f"{v:.4f}" for v in row) for row in AFNI_DFILE)
    path = write(tmp_path, "dfile.r01.1D", text + "\n")
    assert guess_format(path) == "afni_1d"
    dicom = ["x", "y", "z"]
    rec = load_recording(path, sample_period_s=2.0, device_axes=dicom)
    mats = np.array(AFNI_MATRIX).reshape(-1, 3, 4)
    np.testing.assert_allclose(rec.rotations, mats[:, :, :3], atol=2e-6)
    # translations: the matrices rotate about the grid centre c, the file's about mrisim's
    # origin, so t_M = (I - R) c + d for one c; fit c on two rows, check the third
    lhs = np.concatenate([np.eye(3) - mats[i, :, :3] for i in (0, 1)])
    rhs = np.concatenate([mats[i, :, 3] - rec.translations_mm[i] for i in (0, 1)])
    c = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    np.testing.assert_allclose(
        (np.eye(3) - mats[2, :, :3]) @ c + rec.translations_mm[2], mats[2, :, 3], atol=2e-3
    )
    # the matrix file itself is read as the head motion
    mat_path = write(
        tmp_path,
        "mat.r01.vr.aff12.1D",
        "# 3dvolreg matrices (DICOM-to-DICOM, row-by-row):\n"
        + "\n".join(" ".join(map(str, r)) for r in AFNI_MATRIX),
    )
    rec_m = load_recording(mat_path, sample_period_s=2.0, device_axes=dicom)
    np.testing.assert_allclose(rec_m.rotations, mats[:, :, :3])
    np.testing.assert_allclose(rec_m.translations_mm, mats[:, :, 3])
    # default axes: DICOM left-posterior-superior to right-anterior-superior
    a = np.diag([-1.0, -1.0, 1.0])
    default = load_recording(path, sample_period_s=2.0)
    np.testing.assert_allclose(default.rotations[1], a @ rec.rotations[1] @ a.T, atol=1e-12)


# --------------------------------------------------------------------------- fMRIPrep


def test_fmriprep_confounds_file_is_fsl_par_and_gives_its_own_framewise_displacement():
    assert guess_format(NILEARN_TSV) == "fmriprep_tsv"
    rec = load_recording(NILEARN_TSV, sample_period_s=2.0, device_axes=["x", "y", "z"])
    assert rec.n_samples == 30
    # back to MCFLIRT's parameters with FSL's rotmat2euler, by hand
    params = []
    for r, d in zip(rec.rotations, rec.translations_mm, strict=True):
        r_c, t_c = inverse(r, d)
        cy = np.hypot(r_c[0, 0], r_c[0, 1])
        angles = [
            np.arctan2(r_c[1, 2] / cy, r_c[2, 2] / cy),
            np.arcsin(-r_c[0, 2]),
            np.arctan2(r_c[0, 1], r_c[0, 0]),
        ]
        params.append([*t_c, *angles])
    params = np.array(params)
    lines = NILEARN_TSV.read_text().splitlines()
    table = np.array([[float(v) for v in ln.split("\t")[:6]] for ln in lines[1:]])
    np.testing.assert_allclose(params, table, atol=1e-12)
    # Power's framewise displacement (mm, rad on a 50 mm sphere), as fMRIPrep writes it
    step = np.abs(np.diff(params, axis=0))
    fd = step[:, :3].sum(axis=1) + 50.0 * step[:, 3:].sum(axis=1)
    fd_file = np.array([float(ln.split("\t")[6]) for ln in lines[2:]])
    # 27 of the 29 steps agree to the file's digits; the FD of volume 2 (after the first
    # row, which holds zeros) and of volume 12 (off by exactly 0.02: one digit) do not
    # follow from the motion columns: nilearn's test file was edited by hand there
    keep = np.setdiff1d(np.arange(29), [0, 10])
    np.testing.assert_allclose(fd[keep], fd_file[keep], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(abs(fd[10] - fd_file[10]), 0.02, atol=1e-8)


# --------------------------------------------------------------------------- MNE


def mne_quat_to_rot(b, c, d):
    """mne.transforms.quat_to_rot, element by element."""
    a = np.sqrt(max(0.0, 1.0 - b * b - c * c - d * d))
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - b * b - c * c],
        ]
    )


# Rows 1, 7 and 12 of mne-testing-data SSS/test_move_anon_raw.pos (MaxFilter -headpos).
MNE_POS = """ Time       q1       q2       q3       q4       q5       q6       g-value  error    velocity
     9.000  0.07350  0.01097  0.04017  0.00752 -0.01957  0.07441  0.99957  0.00133  0.00183
    14.660  0.09139  0.00928  0.04368  0.00728 -0.02380  0.07448  0.99940  0.00132  0.00783
    15.000  0.14657  0.00640  0.05182  0.00775 -0.03325  0.07323  0.99922  0.00101  0.07575
"""


def test_mne_pos_rows_are_dev_head_t_and_are_inverted(tmp_path):
    path = write(tmp_path, "test_move_anon_raw.pos", MNE_POS)
    assert guess_format(path) == "mne_pos"
    rec = load_recording(path)
    np.testing.assert_allclose(rec.t_s, [9.0, 14.66, 15.0])
    rows = np.array([ln.split() for ln in MNE_POS.splitlines()[1:]], dtype=float)
    for k, row in enumerate(rows):
        want_r, want_d = inverse(mne_quat_to_rot(*row[1:4]), row[4:7])
        np.testing.assert_allclose(rec.rotations[k], want_r, atol=1e-12)
        np.testing.assert_allclose(rec.translations_mm[k], 1e3 * want_d, atol=1e-9)
    # the head turn since the first row, in the device frame: R_rel = R(t) R(t0)^T
    rel, _ = relative_to(
        rec.rotations, rec.translations_mm, rec.rotations[0], rec.translations_mm[0]
    )
    q_a, q_b = rows[0, 1:4], rows[2, 1:4]
    w_a, w_b = np.sqrt(1 - q_a @ q_a), np.sqrt(1 - q_b @ q_b)
    # dev_head quaternions qa, qb: the head-to-device turn is conj(qb) qa; its scalar part
    scalar = w_a * w_b + q_a @ q_b
    np.testing.assert_allclose(
        np.degrees(np.arccos(np.clip(np.trace(rel[2]) / 2 - 0.5, -1, 1))),
        np.degrees(2 * np.arccos(scalar)),
        atol=1e-9,
    )


# --------------------------------------------------------------------------- XPACE

XPACE_LOG = """# libXPACE log file
# the data are in scanner coordinates, see start log file for transform
# pose data listed are relative to the initital pose
@11.556 142.285 190.512 ( 0.648970242 0.0581997974 -0.0450109512 ) -0.757247959
# frame time x_mm y_mm z_mm ( qx qy qz ) q0 status diff_distance diff_rotation accept_decision
210520 318526901 -0.00567122 -0.00738533 -0.0038984 ( -1.66645475e-06 -7.29893509e-05 -3.55722732e-05 ) 1 + 0 0 *
[1] - --.-
211563 330845821 -0.023077 0.115193 -0.134609 ( -0.000302374596 -0.000111433073 -7.44677818e-05 ) 0.99999994 + 0 0 *
211565 330869446 0.5 0.5 0.5 ( 0.0 0.0 0.0 ) 1 ! 0 0 *
211567 330893070 -0.023 0.115 -0.134 ( -0.0003 -0.0001 -7.4e-05 ) 1 + 0 0 *
"""


def test_xpace_log_matches_xpacetools_documented_absolute_pose(tmp_path):
    """XPaceTools' own test (ApplyTransform): the 211563 line applied to the initial pose."""
    path = write(tmp_path, "xpace_603.log", XPACE_LOG)
    assert guess_format(path) == "xpace_log"
    rec = load_recording(path)
    assert rec.n_samples == 3  # the error row (status !) and the [1] line are dropped
    np.testing.assert_allclose(rec.t_s[:2], [318.526901, 330.845821])
    np.testing.assert_allclose(
        rec.translations_mm[1],
        [11.5116732530409, 142.5136587068272, 190.2938810000333],
        rtol=1e-7,
    )
    qr, qi, qj, qk = -0.757048547933802, 0.649208525325884, 0.058222238832546, -0.044899839315438
    want = np.array(
        [
            [1 - 2 * (qj * qj + qk * qk), 2 * (qi * qj - qk * qr), 2 * (qi * qk + qj * qr)],
            [2 * (qi * qj + qk * qr), 1 - 2 * (qi * qi + qk * qk), 2 * (qj * qk - qi * qr)],
            [2 * (qi * qk - qj * qr), 2 * (qj * qk + qi * qr), 1 - 2 * (qi * qi + qj * qj)],
        ]
    )
    np.testing.assert_allclose(rec.rotations[1], want, atol=1e-6)


# --------------------------------------------------------------------------- CSV


def test_csv_column_map_quaternion_metres_device_to_head(tmp_path):
    a = np.radians(30.0)
    path = write(
        tmp_path,
        "tracker.tsv",
        "time_ms\tqw\tqx\tqy\tqz\tx_m\ty_m\tz_m\n"
        f"0\t1\t0\t0\t0\t0\t0\t0\n"
        f"20\t{np.cos(a / 2)}\t0\t0\t{np.sin(a / 2)}\t0.01\t0.02\t-0.03\n",
    )
    cols = CsvColumns(
        time="time_ms",
        time_unit="ms",
        translation=("x_m", "y_m", "z_m"),
        translation_unit="m",
        rotation="quaternion",
        rotation_columns=["qw", "qx", "qy", "qz"],
        quaternion_order="wxyz",
        transform="device_to_head",
        delimiter="tab",
    )
    rec = load_recording(path, format="csv", columns=cols)
    np.testing.assert_allclose(rec.t_s, [0.0, 0.02])
    want_r, want_d = inverse(rz(a), np.array([10.0, 20.0, -30.0]))
    np.testing.assert_allclose(rec.rotations[1], want_r, atol=1e-12)
    np.testing.assert_allclose(rec.translations_mm[1], want_d, atol=1e-12)


@pytest.mark.parametrize(
    ("rotation", "cols", "values", "extra", "want"),
    [
        (
            "euler",
            ["a", "b", "c"],
            [10, 20, 30],
            {"euler_order": "zyx", "euler_frame": "intrinsic"},
            rz(np.radians(10)) @ ry(np.radians(20)) @ rx(np.radians(30)),
        ),
        (
            "euler",
            ["a", "b", "c"],
            [0.1, 0.2, 0.3],
            {"angle_unit": "rad"},
            rz(0.3) @ ry(0.2) @ rx(0.1),
        ),
        ("rotvec", ["a", "b", "c"], [0, 0, 0.25], {"angle_unit": "rad"}, rz(0.25)),
        ("matrix", list("abcdefghi"), list(rx(0.4).ravel()), {}, rx(0.4)),
    ],
)
def test_csv_rotation_kinds(tmp_path, rotation, cols, values, extra, want):
    header = ",".join(["t", "x", "y", "z", *cols])
    zero = ",".join(
        [
            "0",
            "0",
            "0",
            "0",
            *map(str, np.eye(3).ravel() if rotation == "matrix" else [0] * len(cols)),
        ]
    )
    path = write(tmp_path, "m.csv", f"{header}\n{zero}\n1,1,2,3,{','.join(map(str, values))}\n")
    spec = CsvColumns(
        time="t", translation=("x", "y", "z"), rotation=rotation, rotation_columns=cols, **extra
    )
    rec = load_recording(path, format="csv", columns=spec)
    np.testing.assert_allclose(rec.rotations[1], want, atol=1e-12)
    np.testing.assert_allclose(rec.translations_mm[1], [1, 2, 3])


# --------------------------------------------------------------------------- bad files


@pytest.mark.parametrize(
    ("name", "text", "kwargs", "match"),
    [
        ("m.par", "0 0 0 0 0 0\n2 1 0 0 0 0\n", {"sample_period_s": 2.0}, "looks like degrees"),
        ("m.par", "0 0 0 0 0 0\n0 0 0 0 0\n", {"sample_period_s": 2.0}, "line 2: 5 columns"),
        ("m.par", "0 0 0 0 0 0\n0 0 0 0 0 0\n", {}, "give sample_period_s"),
        (
            "rp_a.txt",
            "0 0 0 0 0 0\n0 0 x 0 0 0\n",
            {"sample_period_s": 2.0},
            "line 2: expected numbers",
        ),
        ("h.pos", MNE_POS.replace("14.660", "8.000"), {}, "line 3: time 8 s does not increase"),
        ("h.pos", MNE_POS.replace("0.00728 -0.02380", "7.28 -0.02380"), {}, "metres"),
        (
            "c.tsv",
            "trans_x\ttrans_y\ttrans_z\trot_x\trot_y\n0\t0\t0\t0\t0\n",
            {"sample_period_s": 1.0},
            "lacks column",
        ),
        ("c.txt", "0 0 0 0 0 0\n1 1 1 1 1 1\n", {}, "cannot tell the format"),
        ("t.csv", "t_s,tx_mm,ty_mm,tz_mm,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n", {}, "two samples"),
    ],
)
def test_bad_files_give_one_line(tmp_path, name, text, kwargs, match):
    path = write(tmp_path, name, text)
    with pytest.raises(MrisimInputError, match=match) as info:
        load_recording(path, where="motion[0].file", **kwargs)
    assert "\n" not in str(info.value) and str(info.value).startswith("motion[0].file: ")


def test_axes_matrix_rejects_repeats():
    with pytest.raises(MrisimInputError, match="each of x, y, z once"):
        axes_matrix(["x", "x", "z"], where="device_axes")
    np.testing.assert_array_equal(
        axes_matrix(["-y", "x", "z"], where="a"), [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    )
