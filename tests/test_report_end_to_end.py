"""The report on a small fixture store logged exactly as docs/tracking.md says.

The store: Table 1 in two sweeps (the older holds DFT+SVM, which the newer lacks; the newer
holds two FINISHED runs of 4K CNN1+DA2, and a FAILED run of 4K CNN1+DA2+SVM with an absurd MAP
that must be ignored; 4K CNN1+DA1 only FAILED, so missing). Table 2 at profile ``smoke`` with
FC {1K, 4K} x DynThrs {off, on} x five methods x three folds (fold 2 the paper's split), GPLVM
4K on missing, and one older run at profile ``paper`` (FC 2K) that a smoke table must not mix
in. A tiny capture is the test sequence of every fold.
"""

from __future__ import annotations

import csv
import io
import re
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from config_support import representation as representation_mapping

pytest.importorskip("mlflow")

from config_support import table2_declaration  # noqa: E402
from mlflow.entities import Metric, Param, RunTag  # noqa: E402
from mlflow.tracking import MlflowClient  # noqa: E402

from mvvbench.report import write_report  # noqa: E402
from mvvbench.report.tables import PAPER_TABLE1_MAP_PCT  # noqa: E402
from mvvbench.report.tables import PAPER_TABLE2_ROWS as TABLE2_METHODS
from mvvbench.skeleton.joints import NUM_JOINTS, PARENTS, Skeleton  # noqa: E402
from mvvbench.skeleton.kinematics import forward_kinematics  # noqa: E402

COMMIT = "0123456789abcdef0123456789abcdef01234567"
COMMAND = "mvvbench report sqlite:///fixture.db"
CLASS_NAMES = ["t_pose", "arms_up", "squat", "lunge", "kick"]
TEST_FRAMES = 12
MISSING_TABLE2 = ("GPLVM", 4096, True)
FOLDS = ("0", "1", "2")
PAPER_FOLD = "2"


def fold_offset(method: str, fold: str) -> float:
    """A fold's departure from the cell's mean, in units of the metric's spread: sums to 0 over FOLDS."""
    return (int(fold) - 1) * (1.0 + 0.1 * TABLE2_METHODS.index(method))


def position_error(method: str, fc: int, dynthresh: bool, fold: str | None = None) -> float:
    """The fixture's MPJPE of a Table 2 cell (mm; its mean over folds without ``fold``): distinct per
    cell, lower with DynThrs on, 2 mm per unit of fold offset."""
    mean = 100.0 + 10.0 * TABLE2_METHODS.index(method) + (5.0 if fc == 4096 else 0.0) - (3.0 if dynthresh else 0.0) + 0.04
    return mean + (2.0 * fold_offset(method, fold) if fold is not None else 0.0)


def angle_error(method: str, fc: int, dynthresh: bool, fold: str | None = None) -> float:
    mean = 10.0 + TABLE2_METHODS.index(method) + (0.5 if fc == 4096 else 0.0) - (0.25 if dynthresh else 0.0) + 0.004
    return mean + (0.1 * fold_offset(method, fold) if fold is not None else 0.0)


def velocity_error(method: str, fold: str | None = None) -> float:
    """mm per frame: REG the roughest, the NLE methods the smoothest."""
    mean = {"NN": 6.0, "PLE": 5.5, "GP": 4.0, "GPLVM": 4.2, "REG": 9.0}[method]
    return mean + (0.2 * fold_offset(method, fold) if fold is not None else 0.0)


def half_width(values: list[float]) -> float:
    from scipy import stats

    return float(stats.t.ppf(0.975, len(values) - 1) * np.std(values, ddof=1) / np.sqrt(len(values)))


class FixtureStore:
    """Logs sweeps and cells with controlled start and end times (milliseconds)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.uri = f"sqlite:///{root / 'mlflow.db'}"
        self.client = MlflowClient(tracking_uri=self.uri)
        self.experiments = {
            t: self.client.create_experiment(f"mvvbench-{t}", artifact_location=(root / "artifacts" / t).as_uri())
            for t in ("table1", "table2")
        }
        self.files = root / "files"
        self.files.mkdir()

    def sweep(self, table: str, start_ms: int, profile: str) -> str:
        run = self.client.create_run(
            self.experiments[table],
            start_time=start_ms,
            run_name=f"{table}-sweep-{start_ms}",
            tags={"mvvbench.role": "sweep", "mvvbench.table": table, "mvvbench.profile": profile},
        )
        return run.info.run_id

    def cell(
        self,
        table: str,
        sweep_id: str,
        row: str,
        *,
        start_ms: int,
        end_ms: int,
        params: dict,
        metrics: dict,
        artifacts: dict[str, bytes],
        profile: str = "smoke",
        status: str = "FINISHED",
        capture_path: str = "",
    ) -> str:
        tags = {
            "mlflow.parentRunId": sweep_id,
            "mvvbench.role": "cell",
            "mvvbench.table": table,
            "mvvbench.row": row,
            "mvvbench.cell_digest": f"{table}-{row}-{params}",
            "mvvbench.profile": profile,
            "mvvbench.git_commit": "feedbeef" * 5,
            "mvvbench.capture_path": capture_path,
        }
        run = self.client.create_run(self.experiments[table], start_time=start_ms, run_name=f"{row}-{start_ms}")
        run_id = run.info.run_id
        dynthresh = params.get("dynthresh", "false") == "true"
        representation = representation_mapping(
            "spatial", ["voxel_size_m=0.1", "histogram.bins=16", f"dynthresh.enabled={str(dynthresh).lower()}"]
        )
        config = {"representation": representation}
        flat = {**params, "representation.histogram.bins": "16", "representation.voxel_size_m": "0.1"}
        self.client.log_batch(
            run_id,
            metrics=[Metric(k, v, end_ms, 0) for k, v in metrics.items()],
            params=[Param(k, str(v)) for k, v in flat.items()],
            tags=[RunTag(k, v) for k, v in tags.items()],
        )
        folder = self.files / run_id
        folder.mkdir()
        for name, content in {"config.yaml": yaml.safe_dump(config).encode(), **artifacts}.items():
            (folder / name).write_bytes(content)
        self.client.log_artifacts(run_id, str(folder))
        if status == "FAILED":
            self.client.set_tag(run_id, "mvvbench.error", "RuntimeError: out of memory")
        self.client.set_terminated(run_id, status=status, end_time=end_ms)
        return run_id


def confusion_csv(diagonal: int) -> bytes:
    n = len(CLASS_NAMES)
    counts = np.full((n, n), 1, dtype=int) + np.eye(n, dtype=int) * (diagonal - 1)
    counts[n - 1] = 0  # a class absent from the test set: its row stays 0 when normalised
    lines = [",".join(CLASS_NAMES)] + [",".join(map(str, row)) for row in counts]
    return ("\n".join(lines) + "\n").encode()


def table1_cell(
    store: FixtureStore, sweep: str, row: str, fc: int, map_pct: float, *, start: int, end: int, status: str = "FINISHED"
) -> str:
    descriptor = "DFT" if row == "DFT+SVM" else "CNN1"
    augment = {"DFT+SVM": "none", "CNN1+DA1": "da1"}.get(row, "da2")
    classifier = "SVM" if row.endswith("SVM") else "softmax"
    return store.cell(
        "table1",
        sweep,
        row,
        start_ms=start,
        end_ms=end,
        params={"descriptor": descriptor, "augment": augment, "classifier": classifier, "fc": fc},
        metrics={"map_pct": map_pct, "accuracy_pct": map_pct - 1.0},
        artifacts={"confusion_matrix.csv": confusion_csv(diagonal=int(map_pct) // 10)},
        status=status,
    )


def ground_truth_positions() -> np.ndarray:
    """(T, 21, 3) metres: the standard skeleton turning on the spot."""
    angles = np.linspace(0.0, np.pi / 2, TEST_FRAMES)
    rotations = np.zeros((TEST_FRAMES, NUM_JOINTS, 4))
    rotations[..., 0] = 1.0
    rotations[:, 0] = np.stack([np.cos(angles / 2), 0 * angles, 0 * angles, np.sin(angles / 2)], axis=1)
    roots = np.tile([0.0, 0.0, 0.93], (TEST_FRAMES, 1))
    return forward_kinematics(Skeleton.standard(), rotations, roots)[0]


def write_test_capture(path: Path, truth: np.ndarray) -> None:
    """A two-camera chroma-key capture of TEST_FRAMES: blue backdrop, the true skeleton painted thick in red."""
    import cv2

    from mvvbench.capture.camera import Camera
    from mvvbench.capture.format import CaptureMetadata
    from mvvbench.capture.writer import CaptureWriter

    cameras = [
        Camera.look_at(f"cam{i}", eye, np.array([0.0, 0.0, 0.9]), focal_px=110.0, width=160, height=120)
        for i, eye in enumerate([np.array([0.0, -4.0, 1.2]), np.array([4.0, 0.0, 1.2])])
    ]
    metadata = CaptureMetadata(
        dataset="ballet",
        generator="tests",
        generator_version="0",
        seed=0,
        volume_min=np.array([-1.5, -1.5, 0.0]),
        volume_max=np.array([1.5, 1.5, 2.2]),
        frame_rate=25.0,
        camera_count=len(cameras),
        sequence="ballet_5",
    )
    with CaptureWriter(path, metadata=metadata, cameras=cameras) as writer:
        for i in range(TEST_FRAMES):
            images = []
            for camera in cameras:
                image = np.zeros((120, 160, 3), np.uint8)
                image[...] = (200, 60, 30)  # BGR: a blue backdrop
                pixels = camera.project(truth[i]).round().astype(int)
                for joint, parent in enumerate(PARENTS):
                    if parent >= 0:
                        cv2.line(image, tuple(pixels[joint]), tuple(pixels[parent]), (70, 90, 190), 7)
                images.append(image)
            writer.write_frame(i * 40_000_000, images)


def per_frame_artifacts(method: str, fc: int, dynthresh: bool, truth: np.ndarray) -> dict[str, bytes]:
    rng = np.random.default_rng(4 * TABLE2_METHODS.index(method) + 2 * (fc == 4096) + dynthresh)
    mean_mm = position_error(method, fc, dynthresh)
    estimate = truth + rng.normal(0.0, mean_mm / 1000 / 1.6, truth.shape)
    frames = np.arange(TEST_FRAMES)
    per_frame_mm = np.linalg.norm(estimate - truth, axis=2).mean(axis=1) * 1000
    angles = ["" if method == "REG" else f"{angle_error(method, fc, dynthresh) + np.sin(i):.4f}" for i in frames]
    rows = ["frame_index,angle_error_deg,position_error_mm"]
    rows += [f"{i},{a},{e:.4f}" for i, a, e in zip(frames, angles, per_frame_mm, strict=True)]
    npz = io.BytesIO()
    np.savez(npz, frame_index=frames, positions_est=estimate, positions_true=truth)
    content = npz.getvalue()
    return {"per_frame_errors.csv": ("\n".join(rows) + "\n").encode(), "predictions.npz": content}


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> FixtureStore:
    root = tmp_path_factory.mktemp("report_store")
    store = FixtureStore(root)
    truth = ground_truth_positions()
    capture = root / "ballet_5.mcap"
    write_test_capture(capture, truth)

    old1, new1 = store.sweep("table1", 1_000, "smoke"), store.sweep("table1", 5_000, "smoke")
    table1_cell(store, old1, "DFT+SVM", 4096, 70.123, start=1_100, end=1_200)
    table1_cell(store, old1, "CNN1+DA2", 4096, 60.0, start=1_300, end=1_400)
    table1_cell(store, new1, "CNN1+DA2", 4096, 78.0, start=5_100, end=6_000)
    table1_cell(store, new1, "CNN1+DA2", 4096, 81.456, start=5_200, end=7_000)
    table1_cell(store, new1, "CNN1+DA2+SVM", 4096, 88.5, start=5_300, end=5_900)
    table1_cell(store, new1, "CNN1+DA2+SVM", 4096, 99.99, start=5_400, end=9_000, status="FAILED")
    table1_cell(store, new1, "CNN1+DA1", 4096, 99.98, start=5_500, end=9_100, status="FAILED")

    old2 = store.sweep("table2", 2_000, "paper")
    store.cell(
        "table2",
        old2,
        "NN",
        start_ms=2_100,
        end_ms=2_200,
        profile="paper",
        params={**table2_declaration("NN"), "fc": 2048, "dynthresh": "true"},
        metrics={"angle_error_deg": 1.0, "position_error_mm": 1.0},
        artifacts={},
    )
    sweep2 = store.sweep("table2", 8_000, "smoke")
    t = 8_100
    for method in TABLE2_METHODS:
        for fc in (1024, 4096):
            for dynthresh in (False, True):
                if (method, fc, dynthresh) == MISSING_TABLE2:
                    continue
                for fold in FOLDS:
                    mpjpe = position_error(method, fc, dynthresh, fold)
                    metrics = {
                        "position_error_mm": mpjpe,
                        "position_error_cumulative_mm": 21 * mpjpe,
                        "pa_mpjpe_mm": mpjpe - 20.0,
                        "pck150_pct": 80.0,
                        "velocity_error_mm": velocity_error(method, fold),
                        "acceleration_error_mm": velocity_error(method, fold) / 2,
                    }
                    if method != "REG":
                        metrics["angle_error_deg"] = angle_error(method, fc, dynthresh, fold)
                        metrics["root_yaw_error_deg"] = 3.0 + int(fold)
                    if method in ("GP", "GPLVM"):
                        metrics["mean_predictive_variance"] = 0.0123
                    params = {**table2_declaration(method), "fc": fc, "dynthresh": str(dynthresh).lower()}
                    store.cell(
                        "table2",
                        sweep2,
                        method,
                        start_ms=t,
                        end_ms=t + 50,
                        capture_path=str(capture),
                        params=params | {"fold": fold, "paper_split": str(fold == PAPER_FOLD).lower()},
                        metrics=metrics,
                        artifacts=per_frame_artifacts(method, fc, dynthresh, truth),
                    )
                    t += 100
    return store


@pytest.fixture(scope="module")
def report(store: FixtureStore) -> tuple[Path, list[Path]]:
    out_dir = store.root / "reports"
    return out_dir, write_report(store.uri, out_dir, commit=COMMIT, command=COMMAND)


def markdown_rows(path: Path) -> dict[str, list[str]]:
    """First table of a Markdown file: first cell (joined with the second for Table 2) -> cells."""
    rows = {}
    for line in path.read_text().split("\n\n## ")[0].splitlines():
        if line.startswith("| ") and not line.startswith("| :") and not line.startswith("| ---"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            rows[cells[0] if path.name == "table1.md" else f"{cells[0]} {cells[1]}"] = cells
    return rows


def test_table1_cells_follow_the_selection_rule(report):
    rows = markdown_rows(report[0] / "table1.md")
    assert rows["DFT+SVM"][3] == "70.12", "a cell the newest sweep lacks comes from the older sweep"
    assert rows["4K CNN1+DA2"][3] == "81.46", "the newest sweep wins, and in it the run that ended last"
    assert rows["4K CNN1+DA2"][4] == "80.46"
    assert rows["4K CNN1+DA2+SVM"][3] == "88.50", "a FAILED run is never a cell"


def test_table1_shows_the_papers_map_beside_ours(report):
    rows = markdown_rows(report[0] / "table1.md")
    assert rows["Row"][-1].startswith("MAP % (paper")
    for row, published in PAPER_TABLE1_MAP_PCT.items():
        label = row if row == "DFT+SVM" else f"4K {row}"
        assert rows[label][-1] == f"{published:.2f}"


def test_missing_cell_is_marked_with_a_footnote_never_filled(report):
    text = (report[0] / "table1.md").read_text()
    rows = markdown_rows(report[0] / "table1.md")
    assert rows["4K CNN1+DA1"][3:5] == ["—", "—"]
    assert "- **—** no FINISHED run" in text
    with open(report[0] / "table1.csv") as f:
        record = {r["row"]: r for r in csv.DictReader(f)}["4K CNN1+DA1"]
    assert (record["status"], record["map_pct"], record["run_id"]) == ("missing", "", "")
    assert "99.9" not in text and "99.9" not in (report[0] / "table1.csv").read_text()


def shown(values: list[float], number: str) -> str:
    """How a cell over folds renders: the mean ± the half-width of its 95% interval."""
    return f"{np.mean(values):{number}} ± {half_width(values):{number}}"


def test_table2_cells_and_markers(report):
    rows = markdown_rows(report[0] / "table2.md")
    angles = {d: [angle_error("NN", 1024, d, f) for f in FOLDS] for d in (False, True)}
    positions = {d: [position_error("NN", 1024, d, f) for f in FOLDS] for d in (False, True)}
    assert rows["NN 1K"][2:] == [
        shown(angles[False], ".2f"),
        shown(angles[True], ".2f"),
        shown(positions[False], ".1f"),
        shown(positions[True], ".1f"),
    ]
    assert rows["NN 1K"][2].startswith("10.00 ± ") and rows["NN 1K"][5].startswith("97.0 ± ")
    assert rows["REG 4K"][2:4] == ["n/a", "n/a"], "REG regresses positions only"
    assert rows["REG 4K"][4:] == [shown([position_error("REG", 4096, d, f) for f in FOLDS], ".1f") for d in (False, True)]
    assert rows["GPLVM 4K"][3] == "—" and rows["GPLVM 4K"][5] == "—"
    assert rows["GPLVM 4K"][2] == shown([angle_error("GPLVM", 4096, False, f) for f in FOLDS], ".2f")
    text = (report[0] / "table2.md").read_text()
    assert "Table 2 numbers are not in the text we have" in text


def test_table2_reports_one_profile_only(report):
    rows = markdown_rows(report[0] / "table2.md")
    assert {key.split()[1] for key in rows if key != "Method FC"} == {"1K", "4K"}, "the paper-profile 2K run leaks in"
    assert "2K" not in (report[0] / "table2.csv").read_text()


def test_table2_extra_metrics_and_csv(report):
    with open(report[0] / "table2.csv") as f:
        records = list(csv.DictReader(f))
    assert len(records) == len(TABLE2_METHODS) * 2 * 2
    reg = next(r for r in records if (r["method"], r["fc"], r["dynthresh"]) == ("REG", "1024", "True"))
    assert reg["angle_error_deg"] == "n/a" and reg["mean_predictive_variance"] == "n/a" and reg["root_yaw_error_deg"] == "n/a"
    assert float(reg["position_error_mm"]) == pytest.approx(position_error("REG", 1024, True))
    gp = next(r for r in records if (r["method"], r["fc"], r["dynthresh"]) == ("GP", "4096", "False"))
    assert float(gp["mean_predictive_variance"]) == pytest.approx(0.0123)
    assert "temporal_jitter_mm" not in records[0]
    text = (report[0] / "table2.md").read_text()
    assert "| vel. err. (mm) | accel. err. (mm) |" in text and "jitter" not in text
    velocity = [velocity_error("NN", f) for f in FOLDS]
    position = [position_error("NN", 1024, False, f) for f in FOLDS]
    root_yaw = [3.0 + int(f) for f in FOLDS]
    expected = (
        f"| NN | 1K | off | {shown(position, '.1f')} | — | — | {shown(root_yaw, '.2f')} | {shown([21 * p for p in position], '.1f')} | "
        f"{shown([p - 20 for p in position], '.1f')} | 80.00 ± 0.00 | {shown(velocity, '.1f')} | {shown([v / 2 for v in velocity], '.1f')} | n/a | n/a | n/a |"
    )
    assert expected in text


def test_csv_table_carries_interval_n_and_fold_values(report):
    with open(report[0] / "table2.csv") as f:
        records = {(r["method"], r["fc"], r["dynthresh"]): r for r in csv.DictReader(f)}
    nn = records[("NN", "1024", "False")]
    values = [position_error("NN", 1024, False, f) for f in FOLDS]
    assert nn["folds"] == ";".join(FOLDS)
    assert [float(v) for v in nn["position_error_mm_folds"].split(";")] == pytest.approx(values)
    assert float(nn["position_error_mm"]) == pytest.approx(np.mean(values))
    assert float(nn["position_error_mm_ci95"]) == pytest.approx(half_width(values))
    assert nn["position_error_mm_n"] == str(len(FOLDS))
    missing = records[("GPLVM", "4096", "True")]
    assert [missing[f"position_error_mm{s}"] for s in ("", "_ci95", "_n", "_folds")] == ["", "", "", ""]
    reg = records[("REG", "4096", "True")]
    assert [reg[f"angle_error_deg{s}"] for s in ("", "_ci95", "_n", "_folds")] == ["n/a"] * 4
    with open(report[0] / "table1.csv") as f:
        svm = {r["row"]: r for r in csv.DictReader(f)}["4K CNN1+DA2+SVM"]
    assert (svm["map_pct"], svm["map_pct_ci95"], svm["map_pct_n"], svm["map_pct_folds"], svm["folds"]) == ("88.5", "", "1", "88.5", "paper")


def test_table2_lists_mpjpe_and_root_yaw_per_fold_at_the_papers_configuration(report):
    text = (report[0] / "table2.md").read_text()
    for title in ("MPJPE (mm), FC 4K, DynThrs on", "root yaw error (°), FC 4K, DynThrs on"):
        assert f"## Table 2 per fold: {title}" in text
    mpjpe = text.split("## Table 2 per fold: MPJPE")[1].split("\n\n## ")[0]
    header = "| Method | " + " | ".join(f"fold {f} (ballet_5)" for f in FOLDS) + " | mean ± 95% |"
    assert header in mpjpe
    nn = [position_error("NN", 4096, True, f) for f in FOLDS]
    assert "| NN | " + " | ".join(f"{v:.1f}" for v in nn) + f" | {shown(nn, '.1f')} |" in mpjpe
    assert "| GPLVM | — | — | — | — |" in mpjpe, "GPLVM 4K on has no run"
    yaw = text.split("## Table 2 per fold: root yaw")[1].split("\n\n## ")[0]
    assert "| REG | n/a | n/a | n/a | n/a |" in yaw
    assert "| GP | 3.00 | 4.00 | 5.00 | " in yaw


def test_findings_are_decided_by_their_primary_comparisons_with_holm(report):
    text = (report[0] / "findings.md").read_text()
    summary = {
        row[0]: row for row in (line.strip("|").split(" | ") for line in text.split("\n\n## ")[0].splitlines() if line.startswith("| "))
    }
    summary = {k.strip(): [c.strip() for c in v] for k, v in summary.items()}
    reg = summary["REG is the most accurate method (Table 2, MPJPE)"]
    gp = [position_error("GP", 4096, True, f) - position_error("REG", 4096, True, f) for f in FOLDS]
    assert reg[1] == "FC 4K, DynThrs on: GP - REG, MPJPE mm" and reg[2] == f"{np.mean(gp):+.1f} ± {half_width(gp):.1f}"
    assert reg[3] == "3" and reg[6] == "contradicted", "the fixture's REG is the worst method at every fold"
    assert summary["NLE (GP, GP-LVM) is the smoothest (Table 2, velocity error)"][6] == "reproduced"
    assert summary["REG is the least temporally consistent (Table 2, velocity error)"][6] == "reproduced"
    da = summary["DA2 beats DA1 (Table 1)"]
    assert da[2].startswith("not compared") and da[6] == "undecided" and da[8] == "+3.42 pp", "4K CNN1+DA1 only FAILED"
    assert summary["CNN1 beats the DFT baseline (Table 1)"][3:5] == ["1", "n < 2"], "one fold is not a test"
    assert "## Secondary comparisons (shown, not counted)" in text and "## Primary comparisons, fold by fold" in text
    with open(report[0] / "findings.csv") as f:
        records = list(csv.DictReader(f))
    assert sum(r["role"] == "primary" for r in records) == 8
    assert {r["verdict"] for r in records if r["role"] == "secondary"} == {""}, "secondary comparisons decide nothing"


def _check_latex(text: str) -> None:
    body = re.sub(r"(?<!\\)%.*", "", text)
    depth = 0
    for ch in re.sub(r"\\[{}]", "", body):
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0, "a closing brace without its opening one"
    assert depth == 0, "unbalanced braces"
    assert body.count(r"\begin{tabular}") == body.count(r"\end{tabular}") >= 1
    assert body.count(r"\begin{table}") == body.count(r"\end{table}")
    for tabular in re.findall(r"\\begin\{tabular\}\{(\w+)\}(.*?)\\end\{tabular\}", body, re.S):
        columns = len(tabular[0])
        for line in tabular[1].splitlines():
            if line.endswith(r"\\") and r"\multicolumn" not in line:
                assert len(re.findall(r"(?<!\\)&", line)) == columns - 1, line
    assert not re.search(
        r"(?<!\\)[%_#&](?![^\n]*\\\\)", "".join(row for row in body.splitlines() if "&" not in row and not row.startswith("\\"))
    )


def test_latex_tables_are_balanced_tabulars(report):
    for name in ("table1.tex", "table2.tex"):
        _check_latex((report[0] / name).read_text())
    assert r"MAP \% (paper, 4K)" in (report[0] / "table1.tex").read_text()
    assert "---" in (report[0] / "table2.tex").read_text()


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("name", ["fig4_confusion.png", *(f"fig6_per_frame_error_fold_{f}.png" for f in FOLDS)])
def test_figures_are_sensible_pngs(report, name):
    path = report[0] / name
    assert path in report[1]
    width, height = png_size(path)
    assert 600 <= width <= 4000 and 400 <= height <= 4000
    assert path.stat().st_size > 20_000


def test_skeleton_figure_is_drawn_over_the_capture(report):
    pytest.importorskip("mvvbench.capture.reader", reason="fig. 7 reads the capture through the capture reader")
    for fold in FOLDS:
        path = report[0] / f"fig7_skeletons_fold_{fold}.png"
        width, height = png_size(path)
        assert 600 <= width <= 4000 and 400 <= height <= 4000


def test_per_frame_and_skeleton_figures_are_drawn_for_every_fold_and_listed_in_the_index(report):
    text = (report[0] / "index.md").read_text()
    drawn = {p.name for p in report[1] if p.suffix == ".png" and p.parent == report[0]}
    for fold in FOLDS:
        assert f"fig6_per_frame_error_fold_{fold}.png" in drawn
        assert f"(fig6_per_frame_error_fold_{fold}.png)" in text
        caption = f"fold {fold} (ballet_5" + ("; the paper's split)" if fold == PAPER_FOLD else ")")
        assert f"#### Fig. 6, {caption}" in text
    assert "fig6_per_frame_error.png" not in drawn, "no figure of one fold alone stands for the others"


def test_label_names_command_commit_store_and_profile(report, store):
    for name in ("table1.md", "table2.md", "table1.tex", "index.md"):
        text = (report[0] / name).read_text()
        assert COMMIT in text and COMMAND in text and store.uri in text, name
    assert "table2: profile smoke" in (report[0] / "table2.md").read_text()
    assert COMMIT[:12].encode() in (report[0] / "fig4_confusion.png").read_bytes(), "PNG metadata carries the label"


def test_index_links_every_table_and_figure(report):
    text = (report[0] / "index.md").read_text()
    for name in ("table1.md", "table1.tex", "table1.csv", "table2.md", "table2.tex", "table2.csv", "findings.md", "findings.csv"):
        assert f"({name})" in text
    for path in report[1]:
        if path.suffix == ".png":
            assert f"({path.relative_to(report[0]).as_posix()})" in text
    assert "FC 4K, DynThrs on" in text, "the figures are at the paper's configuration (widest FC, DynThrs on)"
    assert "did not finish: 2 FAILED" in text


def test_cli_positional_tracking_uri_writes_the_report(store, tmp_path, monkeypatch):
    from mvvbench.cli import main

    monkeypatch.chdir(tmp_path)
    # A profile with no runs keeps this a test of the wiring: no figure beyond fig. 4 is drawn.
    main(["report", store.uri, "out_dir=cli_reports", "report.runs_profile=none-run", "report.figures.dpi=40"])
    text = (tmp_path / "cli_reports" / "table1.md").read_text()
    assert f"> Command: mvvbench report tracking_uri={store.uri} out_dir=cli_reports" in text
    assert f"> Tracking URI: {store.uri}" in text
    assert "table1: profile none-run" in text


def test_strict_report_refuses_a_figure_it_cannot_draw(store, tmp_path):
    from mvvbench.report import ReportError
    from mvvbench.report.write import default_settings

    settings = default_settings()
    settings.strict = True
    settings.figures.fc = 2048  # no smoke-profile Table 2 run has this width
    with pytest.raises(ReportError, match="fig6 cannot be drawn"):
        write_report(store.uri, tmp_path / "strict", commit=COMMIT, command=COMMAND, settings=settings)


def test_a_profile_without_runs_gives_all_missing_cells_and_says_what_was_not_drawn(store, tmp_path):
    from mvvbench.report.write import default_settings

    settings = default_settings()
    settings.runs_profile = "paper-profile-never-run"
    out_dir = tmp_path / "empty"
    written = write_report(store.uri, out_dir, commit=COMMIT, command=COMMAND, settings=settings)
    for name in ("table1.md", "table2.md"):
        rows = markdown_rows(out_dir / name)
        values = [v for key, cells in rows.items() if key not in ("Row", "Method FC") for v in cells[2:]]
        assert not [v for v in values if re.fullmatch(r"\d+\.\d+", v) and v not in {f"{p:.2f}" for p in PAPER_TABLE1_MAP_PCT.values()}], (
            f"{name} holds a value without a run"
        )
    assert {p.name for p in written if p.suffix == ".png"} == {"fig4_confusion.png"}
    index = (out_dir / "index.md").read_text()
    assert "- fig6: no FINISHED Table 2 run" in index and "- fig7: no FINISHED Table 2 run" in index


def test_volume_pictures_of_a_test_frame(report):
    pytest.importorskip("mvvbench.volume.pictures", reason="the volume pictures are the volume stage's")
    pictures = [p for p in report[1] if p.parent.name == "volume"]
    assert pictures, "no PVH or histogram picture written"
    for path in pictures:
        width, height = png_size(path)
        assert width >= 300 and height >= 200
