"""``make tables`` on a folder of hand-made result JSONs: the expected cells, "not run" elsewhere, odd files listed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import command

from crossdex.errors import CrossDexError
from crossdex.hands import registry
from crossdex.reports.page import build_tables
from crossdex.reports.tables import NOT_RUN, load_results

H100 = "NVIDIA H100 80GB HBM3"
CROSSDEX = {"k": 9, "objective": "dexpilot", "action_mode": "eigengrasp"}  # what train_teacher records today
# The results below score the paper's hands; an average over a split is starred where the registry has more hands
# of that split (they are not run).
TRAIN_STAR = "" if set(registry.train_hand_names()) <= {"shadow", "allegro", "svh", "ability"} else "*"
UNSEEN_STAR = "" if set(registry.test_hand_names()) <= {"leap", "inspire"} else "*"


def _write(folder: Path, name: str, kind: str, metrics: dict, config: dict, date: str = "2026-12-20T10:00:00+00:00",
           device: str = H100) -> None:
    record = {"kind": kind, "command": "test", "commit": "abc", "device": device, "date": date, "wall_s": 1.0,
              "metrics": metrics, "config": config}
    (folder / f"{name}.json").write_text(json.dumps(record))


def _teacher(obj: str, success: dict, run: str, seed: int = 0, envs: int = 8192, **config) -> tuple[dict, dict]:
    metrics = {"object": obj, "iterations": 100, "episodes_per_hand": 512, "success": success,
               "checkpoint": f"/runs/{run}/model_99.pt"}
    return metrics, {"object": obj, "envs": envs, "iters": 100, "seed": seed, **CROSSDEX, **config}


@pytest.fixture
def tables(tmp_path):
    d = tmp_path / "results"
    (d / "sub").mkdir(parents=True)
    full = {"shadow": 0.8, "allegro": 0.6, "svh": 0.4, "ability": 0.2, "leap": 0.5, "inspire": 0.1}
    _write(d, "t-mug-a-old", "teacher_eval", *_teacher("025_mug", {"shadow": 0.0}, "a"),
           date="2026-12-19T10:00:00+00:00")  # superseded by the newer result of the same run
    _write(d, "t-mug-a", "teacher_eval", *_teacher("025_mug", full, "a"))
    _write(d, "t-mug-b", "teacher_eval", *_teacher("025_mug", {"shadow": 0.6, "allegro": 0.4, "svh": 0.2,
                                                               "ability": 0.0}, "b", seed=1, envs=4096))
    # make eval of run a on LEAP later: its value replaces run a's leap
    _write(d / "sub", "t-mug-a-eval", "teacher_eval",
           {"object": "025_mug", "iterations": 100, "episodes_per_hand": 512, "success": {"leap": 0.7},
            "checkpoint": "/runs/a/model_99.pt"},
           {"ckpt": "/runs/a/model_99.pt", "seed": 1, "num_eigengrasps": 9, "retarget_objective": "dexpilot",
            "action_mode": "eigengrasp", "obs_hand_dof": False, "obs_embodiment_label": False,
            "obs_mount_offset": False}, date="2026-12-21T10:00:00+00:00")
    _write(d / "sub", "t-mug-a-forced", "teacher_eval",  # scored with the official test: its own main table
           {"object": "025_mug", "iterations": 100, "episodes_per_hand": 512, "success": {"leap": 0.95},
            "success_rule": "forced_lift", "checkpoint": "/runs/a/model_99.pt"},
           {"ckpt": "/runs/a/model_99.pt", "seed": 1, "num_eigengrasps": 9, "retarget_objective": "dexpilot",
            "action_mode": "eigengrasp", "obs_hand_dof": False, "obs_embodiment_label": False,
            "obs_mount_offset": False}, date="2026-12-22T10:00:00+00:00")
    _write(d / "sub", "t-mug-a-bent", "teacher_eval",  # evaluated in other env settings: in no table either
           {"object": "025_mug", "iterations": 100, "episodes_per_hand": 512, "success": {"leap": 0.9},
            "checkpoint": "/runs/a/model_99.pt"},
           {"ckpt": "/runs/a/model_99.pt", "seed": 1, "num_eigengrasps": 9, "retarget_objective": "dexpilot",
            "action_mode": "eigengrasp", "obs_hand_dof": False, "obs_embodiment_label": False,
            "obs_mount_offset": False, "eval_env_overrides": {"arm_rest_pose": [0, 0, 0.8, 0, 0, 0]}},
           date="2026-12-23T10:00:00+00:00")
    _write(d, "t-box", "teacher_eval", *_teacher("box", {"shadow": 1.0}, "c", env_overrides={"start_state_fraction": 0.5,
                                                 "arm_action": "delta", "success_rule": "cumulative",
                                                 "reward": {"fall_penalty": 10.0},
                                                 "reset_arm_noise_unit": "range"},
                                                 scene_overrides={"friction": [1.0, 0.005, 0.0001],
                                                                  "stream_per_model": True},  # speed: not named
                                                 ppo_overrides={"runner.arm_init_std": 0.1}), device="cpu")
    _write(d, "t-mustard", "teacher_eval", *_teacher("006_mustard_bottle", {"shadow": 0.95}, "h"))  # paper recipe
    _write(d, "t-mug-i-eval", "teacher_eval",  # an evaluation that names its checkpoint's training overrides
           {"object": "025_mug", "iterations": 100, "episodes_per_hand": 512, "success": {"shadow": 0.33},
            "checkpoint": "/runs/i/model_99.pt"},
           {"ckpt": "/runs/i/model_99.pt", "seed": 1, **CROSSDEX, "env_overrides": {"arm_action": "cartesian"},
            "scene_overrides": {}, "ppo_overrides": {}}, date="2026-12-21T10:00:00+00:00")  # recipe rows by first use
    _write(d, "t-raw", "teacher_eval", *_teacher("025_mug", {"shadow": 0.3}, "d", action_mode="raw"))
    _write(d, "t-vector", "teacher_eval", *_teacher("025_mug", {h: 0.9 for h in ("shadow", "allegro", "svh", "ability")}
                                                    | {"leap": 0.3, "inspire": 0.3}, "e", objective="vector"))
    _write(d, "t-nomount", "teacher_eval", *_teacher("025_mug", {"shadow": 0.25}, "f", mount_noise_std=0.0))
    _write(d, "t-custom", "teacher_eval", *_teacher("025_mug", {"shadow": 0.55}, "g", method="my_method"))
    _write(d, "ft-leap", "finetune_eval",
           {"hand": "leap", "method": "crossdex", "from": "/runs/a/model_99.pt", "objects": ["025_mug"],
            "iterations": 50, "success": {"leap": 0.65}, "kl_coef": 0.1, "episodes_per_hand": 512,
            "checkpoint": "/runs/ft/model_49.pt"},
           {"hand": "leap", "envs": 4096, "iters": 50, "seed": 0, "method": "crossdex", "kl_coef": 0.1, **CROSSDEX,
            "obs_hand_dof": False, "obs_embodiment_label": False, "obs_mount_offset": False})
    _write(d, "ft-leap-bent", "finetune_eval",  # with its recipe: the teacher's plus the finetune's own --env
           {"hand": "leap", "method": "crossdex", "from": "/runs/i/model_99.pt", "objects": ["025_mug"],
            "iterations": 50, "success": {"leap": 0.75}, "kl_coef": 0.1, "episodes_per_hand": 512,
            "checkpoint": "/runs/ft2/model_49.pt"},
           {"hand": "leap", "envs": 4096, "iters": 50, "seed": 0, "method": "crossdex", "kl_coef": 0.1, **CROSSDEX,
            "obs_hand_dof": False, "obs_embodiment_label": False, "obs_mount_offset": False,
            "env_overrides": {"arm_action": "cartesian", "arm_rest_pose": [0, 0, 0.8, 0, 0, 0]},
            "scene_overrides": {}, "ppo_overrides": {}})
    _write(d, "student", "student_eval",
           {"objects": ["a", "b", "c", "d"], "iterations": 10, "success": {"shadow": 0.5, "leap": 0.2},
            "episodes_per_hand": 64},
           {"envs": 1024, "iters": 10, "seed": 0, **CROSSDEX})
    _write(d, "bench", "env_bench", {"envs": 16, "env_steps_per_s": 100.0}, {"steps": 5})
    (d / "broken.json").write_text("{not json")
    results, skipped = load_results(d)
    return build_tables(results, skipped), d


def _num(cell: str) -> float:
    return float(cell.rstrip("*"))


def _approx(value):
    return pytest.approx(value, abs=5e-4)  # cells have three decimals


def test_main_table_pools_runs_and_objects(tables):
    t = tables[0]["main"]
    mug = t.row("state teacher", "crossdex", "025_mug")
    assert [_num(mug[h]) for h in ("shadow", "allegro", "svh", "ability")] == _approx([0.7, 0.5, 0.3, 0.1])
    assert _num(mug["train avg"]) == _approx(0.4) and mug["train avg"].endswith("*") == bool(TRAIN_STAR)
    # leap from the later eval of run a; run b has no unseen hand: starred
    assert (mug["leap"], mug["inspire"], mug["unseen avg"]) == ("0.700*", "0.100*", "0.400*")
    assert mug["recipe"] == "paper"  # the eval-only result of run a takes its run's recipe
    assert mug["protocol"] == f"trained on GPU · 025_mug · seed 0/1 · 4096/8192 envs · 100 it · 512 ep/hand · {H100}"
    box = tables[0]["cpu"].row("state teacher", "crossdex", "box")  # trained on the CPU: its own table
    assert (box["shadow"], box["allegro"], box["train avg"], box["unseen avg"]) == ("1.000", NOT_RUN, "1.000*",
                                                                                      NOT_RUN)
    assert box["recipe"] == ("start states 0.5, arm_action delta, success_rule cumulative, fall_penalty 10.0, "
                             "reset_arm_noise_unit range, friction [1.0, 0.005, 0.0001], arm_init_std 0.1")
    assert box["protocol"] == "trained on CPU · box · seed 0 · 8192 envs · 100 it · 512 ep/hand · cpu"
    # the mean row pools the objects of one recipe (mug and mustard), not the box of another recipe
    mean = t.row("state teacher", "crossdex", "mean of 2 objects")
    assert (mean["recipe"], mean["shadow"], mean["allegro"]) == ("paper", "0.825", "0.500*")
    cartesian = t.row("state teacher", "crossdex", "025_mug", "arm_action cartesian")
    assert (cartesian["shadow"], cartesian["allegro"]) == ("0.330", NOT_RUN)
    crossdex_rows = [row[2:4] for row in t.rows if row[:2] == ["state teacher", "crossdex"]]
    assert crossdex_rows == [["006_mustard_bottle", "paper"], ["025_mug", "paper"], ["mean of 2 objects", "paper"],
                             ["025_mug", "arm_action cartesian"]]
    assert [row[:3] for row in tables[0]["cpu"].rows] == [["state teacher", "crossdex", "box"]]
    assert t.row("state teacher", "mt_raw_a", "025_mug")["shadow"] == "0.300"
    for method in ("mt_raw_oa", "mt_raw_o"):
        row = t.row("state teacher", method)
        assert row["objects"] == "—" and row["shadow"] == NOT_RUN and row["unseen avg"] == NOT_RUN
    paper = t.row("state teacher, paper (Yuan et al. 2025)")
    assert (paper["train avg"], paper["unseen avg"], paper["objects"]) == ("0.892", "0.482", "YCB-5")
    student = t.row("vision student", "crossdex", "4 objects")
    assert (student["shadow"], student["leap"], student["allegro"]) == ("0.500", "0.200", NOT_RUN)
    assert t.row("vision student", "mt_raw_a")["shadow"] == NOT_RUN
    assert t.row("vision student, paper (Yuan et al. 2025)")["train avg"] == "0.800"


def test_retarget_table_shows_each_objectives_net_error_over_its_newest_nets(tmp_path):
    def net(name: str, hand: str, objective: str, err: float, date: str, k: int = 9) -> None:
        _write(tmp_path, name, "retarget_train", {"hand": hand, "fingertip_err_mm": err},
               {"k": k, "objective": objective}, date=date, device="cpu")

    net("p-shadow", "shadow", "position", 1.0, "2026-12-20T10:00:00+00:00")
    net("p-leap", "leap", "position", 3.0, "2026-12-20T10:00:00+00:00")
    net("d-leap-old", "leap", "dexpilot", 100.0, "2026-12-19T10:00:00+00:00")  # replaced by the newer net
    net("d-leap", "leap", "dexpilot", 12.0, "2026-12-21T10:00:00+00:00")
    net("d-leap-k3", "leap", "dexpilot", 50.0, "2026-12-22T10:00:00+00:00", k=3)  # another k: the k table
    net("p-leap-k3", "leap", "position", 7.0, "2026-12-22T10:00:00+00:00", k=3)  # k ablation: DexPilot nets only
    results, _ = load_results(tmp_path)
    t = build_tables(results)
    retarget = t["retarget"]
    assert retarget.columns[2] == "net vs optimizer, mm"
    assert retarget.row("position")["net vs optimizer, mm"] == "2.0 (shadow, leap)"
    assert retarget.row("DexPilot (default)")["net vs optimizer, mm"] == "12.0 (leap)"
    assert retarget.row("vector")["net vs optimizer, mm"] == NOT_RUN
    k = t["eigengrasps"]
    assert k.columns[2] == "net vs optimizer, mm"
    assert (k.row("3")["net vs optimizer, mm"], k.row("9 (default)")["net vs optimizer, mm"]) == ("50.0 (leap)",
                                                                                                 "12.0 (leap)")
    assert k.row("45 (raw MANO joints)")["net vs optimizer, mm"] == NOT_RUN
    other = {row[0]: row for row in t["other"].rows}
    assert other["retarget_train"][1] == "1"  # only the k = 3 position net is left untabulated


def test_ablations_do_not_leak_into_the_main_rows(tables):
    t = tables[0]
    for row in t["main"].rows:
        assert not {"0.900", "0.250", "0.550"} & set(row)  # the vector, no-mount and custom-method results
    vector = t["retarget"].row("vector")
    assert (vector["train avg"], vector["unseen avg"], vector["objects"]) == (f"0.900{TRAIN_STAR}",
                                                                              f"0.300{UNSEEN_STAR}", "1")
    assert vector["paper train / unseen"] == "0.841 / 0.435 (YCB-5)"
    position = t["retarget"].row("position")
    assert (position["train avg"], position["unseen avg"]) == (NOT_RUN, NOT_RUN)
    assert position["paper train / unseen"] == "0.884 / 0.500 (YCB-5)"
    # the default under the recipe the vector run used (paper: mug and mustard); the box's recipe compares nothing
    dexpilot = t["retarget"].row("DexPilot (default)")
    assert (dexpilot["recipe"], dexpilot["objects"]) == ("paper", "2") and dexpilot["train avg"].endswith("*")
    assert _num(dexpilot["train avg"]) == _approx((0.825 + 0.5 + 0.3 + 0.1) / 4)
    assert dexpilot["paper train / unseen"] == "0.892 / 0.482 (YCB-5)"
    assert [row[0] for row in t["retarget"].rows] == ["position", "vector", "DexPilot (default)"]
    # no other k ran: the default row points to the main table
    nine = t["eigengrasps"].row("9 (default)")
    assert (nine["recipe"], nine["train avg"], nine["objects"]) == ("—", "main table", "—")
    assert t["eigengrasps"].row("18")["train avg"] == NOT_RUN
    assert t["eigengrasps"].rows[-1][0] == "45 (raw MANO joints)"  # the identity basis: joint angles as actions
    assert t["randomization"].row("mount randomization off")["train avg"] == "0.250*"
    assert t["randomization"].row("mount randomization on (default)")["train avg"] == dexpilot["train avg"]
    assert t["randomization"].row("hand label observed")["unseen avg"] == NOT_RUN


def test_finetune_table(tables):
    t = tables[0]["finetune"]
    row = t.row("crossdex", "0.1", "leap", "025_mug", "not recorded")  # written before finetuning kept its recipe
    assert (row["success"], row["paper"]) == ("0.650", "0.872")
    bent = t.row("crossdex", "0.1", "leap", "025_mug", "arm_action cartesian, arm_rest_pose [0, 0, 0.8, 0, 0, 0]")
    assert (bent["success"], bent["paper"]) == ("0.750", "0.872")
    assert row["protocol"] == f"025_mug · seed 0 · 4096 envs · 50 it · 512 ep/hand · {H100}"
    assert (t.row("no_pretrain")["success"], t.row("no_pretrain")["paper"]) == (NOT_RUN, "0.758")
    assert (t.row("mt_raw_a")["success"], t.row("mt_raw_a")["paper"]) == (NOT_RUN, "0.798")


def test_runs_trained_on_the_cpu_and_on_a_gpu_get_rows_of_their_own(tmp_path):
    """Two runs of one recipe, one trained at CPU scale, one on a GPU and evaluated later on the CPU: two rows."""
    d = tmp_path / "results"
    d.mkdir()
    _write(d, "gpu-run", "teacher_eval", *_teacher("025_mug", {"shadow": 0.9}, "g"))
    _write(d, "cpu-run", "teacher_eval", *_teacher("025_mug", {"shadow": 0.0}, "c", envs=64), device="cpu")
    _write(d, "gpu-run-eval", "teacher_eval",  # the GPU run's checkpoint evaluated on the CPU: still a GPU run
           {"object": "025_mug", "episodes_per_hand": 64, "success": {"shadow": 0.8, "leap": 0.7},
            "checkpoint": "/runs/g/model_99.pt"},
           {"ckpt": "/runs/g/model_99.pt", "seed": 1, **CROSSDEX}, date="2026-12-21T10:00:00+00:00", device="cpu")
    results, skipped = load_results(d)
    built = build_tables(results, skipped)
    rows = [dict(zip(built[name].columns, row)) for name in ("main", "cpu") for row in built[name].rows
            if row[:3] == ["state teacher", "crossdex", "025_mug"]]
    assert [(r["shadow"], r["leap"], r["protocol"].split(" · ")[0]) for r in rows] == [
        ("0.800", "0.700", "trained on GPU"), ("0.000", NOT_RUN, "trained on CPU")]


def test_the_official_test_has_a_main_table_of_its_own(tmp_path):
    """A result scored by both rules appears in both main tables with each rule's values; one scored by the official
    test alone only in its table."""
    d = tmp_path / "results"
    d.mkdir()
    metrics, config = _teacher("025_mug", {"shadow": 0.9}, "a")
    metrics |= {"success_rule": "forced_lift", "by_success_rule": {"forced_lift": {"success": {"shadow": 0.9}},
                                                                  "consecutive": {"success": {"shadow": 0.6}}}}
    _write(d, "both", "teacher_eval", metrics, config)
    metrics, config = _teacher("006_mustard_bottle", {"allegro": 0.8}, "b")
    _write(d, "official-only", "teacher_eval", metrics | {"success_rule": "forced_lift"}, config)
    results, skipped = load_results(d)
    built = build_tables(results, skipped)
    official, main = built["main_official"], built["main"]
    assert official.title.startswith("Main results, the official code's test")
    assert official.row("state teacher", "crossdex", "025_mug")["shadow"] == "0.900"
    assert official.row("state teacher", "crossdex", "006_mustard_bottle")["allegro"] == "0.800"
    assert main.row("state teacher", "crossdex", "025_mug")["shadow"] == "0.600"
    with pytest.raises(KeyError):
        main.row("state teacher", "crossdex", "006_mustard_bottle")
    with pytest.raises(KeyError):
        built["other"].row("teacher_eval")  # every file is in a table


def test_other_kinds_and_unreadable_files_are_listed(tables):
    t = tables[0]["other"]
    assert t.row("env_bench")["why"] == "kind not tabulated" and t.row("env_bench")["files"] == "1"
    untabulated = t.row("teacher_eval")  # the custom method and the bent-rest-pose evaluations
    assert untabulated["files"] == "2" and untabulated["newest"] == "t-mug-a-bent.json"
    assert t.row("unreadable", "1", "broken.json")["why"].startswith("not valid JSON")
    with pytest.raises(KeyError):
        t.row("finetune_eval")


def test_make_tables_tool_writes_markdown(tables, tmp_path):
    tool = command("tables")
    out = tmp_path / "docs" / "results.md"
    assert tool(["--results", str(tables[1]), "--out", str(out)]) == 0
    text = out.read_text()
    for title in ("## Main results", "## Main results, the official code's test", "## Finetuning on an unseen hand", "## Ablation: retargeting objective",
                  "## Ablation: number of eigengrasps k", "## Ablation: randomization", "## Results not tabulated"):
        assert title in text
    assert f"| vector | paper | not run | 0.900{TRAIN_STAR} | 0.300{UNSEEN_STAR} | 0.841 / 0.435 (YCB-5) | 1 |" in text
    assert "from the 18 result files" in text
    with pytest.raises(CrossDexError, match="not found"):
        tool(["--results", str(tmp_path / "nowhere"), "--out", str(out)])


def test_results_of_one_run_id_are_one_run_wherever_its_checkpoint_lies(tmp_path):
    """A run trained on a GPU node (checkpoint under /root/runs) and evaluated here after the move (another
    folder) is one run: its newer result replaces the older instead of being averaged with it as a second seed."""
    def teacher(name: str, run_id: str, ckpt: str, shadow: float, date: str) -> None:
        metrics, config = _teacher("025_mug", {"shadow": shadow}, "x")
        _write(tmp_path, name, "teacher_eval", {**metrics, "checkpoint": ckpt, "run_id": run_id}, config, date=date)

    teacher("gpu", "20261220T000000Z-aaaaaa", "/root/runs/025_mug/model_249.pt", 0.1, "2026-12-20T00:09:00+00:00")
    teacher("cpu", "20261220T000000Z-aaaaaa", "runs/teacher/moved/model_1299.pt", 0.5, "2026-12-20T01:36:00+00:00")
    row = build_tables(*load_results(tmp_path))["main"].row("state teacher", "crossdex", "025_mug")
    assert row["shadow"] == "0.500"
    teacher("other", "20261221T000000Z-bbbbbb", "/root/runs/025_mug/model_99.pt", 0.3, "2026-12-21T00:00:00+00:00")
    row = build_tables(*load_results(tmp_path))["main"].row("state teacher", "crossdex", "025_mug")
    assert row["shadow"] == "0.400"  # another run id in the same folder: a second run, averaged


def test_results_from_before_run_ids_join_the_run_of_their_checkpoint_folder(tmp_path):
    """A run trained before run ids and resumed after them is one run: its old checkpoints' results (no run_id)
    adopt the id that newer results of the same folder and recipe carry, unless the folder holds several ids."""
    def teacher(name: str, ckpt: str, shadow: float, date: str, run_id: str | None = None, **env) -> None:
        metrics, config = _teacher("025_mug", {"shadow": shadow}, "x", env_overrides=env)
        metrics = {**metrics, "checkpoint": ckpt, **({"run_id": run_id} if run_id else {})}
        _write(tmp_path, name, "teacher_eval", metrics, config, date=date)

    def shadow(recipe: str = "arm_action cartesian") -> str:
        return build_tables(*load_results(tmp_path))["main"].row("state teacher", "crossdex", "025_mug",
                                                                  recipe)["shadow"]

    teacher("old", "/root/runs/025_mug/model_249.pt", 0.1, "2026-12-20T00:09:00+00:00", arm_action="cartesian")
    teacher("old-cpu", "runs/moved/model_1299.pt", 0.3, "2026-12-20T01:00:00+00:00", arm_action="cartesian")
    teacher("new", "/root/runs/025_mug/model_1599.pt", 0.5, "2026-12-20T03:40:00+00:00", "20261220T033546Z-aaaaaa",
            arm_action="cartesian")
    teacher("new-cpu", "runs/moved/model_1599.pt", 0.7, "2026-12-20T03:48:00+00:00", "20261220T033546Z-aaaaaa",
            arm_action="cartesian")
    assert shadow() == "0.700"  # one run: its newest result
    teacher("paper", "/root/runs/025_mug/model_99.pt", 0.2, "2026-12-20T00:01:00+00:00")  # another recipe
    assert shadow("paper") == "0.200" and shadow() == "0.700"
    teacher("second", "/root/runs/025_mug/model_2.pt", 0.9, "2026-12-21T00:00:00+00:00", "20261221T000000Z-bbbbbb",
            arm_action="cartesian")
    # /root/runs/025_mug now holds two ids of that recipe: its old result adopts neither and counts on its own
    assert shadow() == f"{(0.7 + 0.9 + 0.1) / 3:.3f}"


def test_a_student_is_labelled_with_its_teachers_recipe(tmp_path):
    """A student learns in its teachers' env: the recipe column names their settings, recorded as overrides by new
    results, read from the full settings that older ones recorded (only what differs from cfg/env.yaml)."""
    from crossdex.envs.config import load_env_cfg
    from crossdex.rl.env_settings import plain_settings

    d = tmp_path / "results"
    d.mkdir()
    full = plain_settings(load_env_cfg())
    full["arm_action"], full["reward"]["fall_penalty"], full["start_state_fraction"] = "cartesian", 10.0, 0.25
    metrics = {"objects": ["025_mug"], "iterations": 10, "episodes_per_hand": 512, "success": {"shadow": 0.7},
               "checkpoint": "/runs/s/student_9.pt"}
    config = {"objects": ["025_mug"], "envs": 8192, "iters": 10, "seed": 0, **CROSSDEX}
    _write(d, "older", "student_eval", metrics, {**config, **full})
    _write(d, "newer", "student_eval", metrics | {"checkpoint": "/runs/t/student_9.pt"},
           {**config, "env_overrides": {"arm_action": "cartesian"}, "scene_overrides": {}, "ppo_overrides": {}})
    results, skipped = load_results(d)
    main = build_tables(results, skipped)["main"]
    recipes = sorted(row[3] for row in main.rows if row[:2] == ["vision student", "crossdex"] and row[2] != "—")
    assert recipes == ["arm_action cartesian", "arm_action cartesian, fall_penalty 10.0"]


def test_headline_pools_each_ablation_objects_newest_gpu_recipe(tmp_path):
    """Per YCB-5 object the GPU runs of its newest recipe (seeds pooled), chosen once for both rules; an object missing
    under a rule is counted out loud; CPU runs and older recipes stay out."""
    d = tmp_path / "results"
    d.mkdir()
    train = {"shadow": 0.8, "allegro": 0.6, "svh": 0.4, "ability": 0.2}

    curriculum = {"env_overrides": {"start_state_fraction": 0.5, "arm_action": "cartesian"}}
    for seed, value in ((0, 0.2), (1, 0.6)):  # two seeds of the newest recipe: pooled
        metrics, config = _teacher("025_mug", {**train, "shadow": value, "leap": 0.5}, f"mug{seed}", seed=seed,
                                   **curriculum)
        official = {"by_success_rule": {"forced_lift": {"success": {**train, "shadow": 0.5, "leap": 0.1}}}}
        if seed == 1:  # scored from the official start too
            official["by_start"] = {"official": {"forced_lift": {"success": {**train, "shadow": 0.3}}}}
        _write(d, f"mug{seed}", "teacher_eval", metrics | official, config, date="2026-12-21T10:00:00+00:00")
    _write(d, "mug-old", "teacher_eval", *_teacher("025_mug", {h: 0.0 for h in train}, "old"),  # an older recipe
           date="2026-12-19T10:00:00+00:00")
    _write(d, "mug-cpu", "teacher_eval", *_teacher("025_mug", {h: 1.0 for h in train}, "cpu", envs=64, **curriculum),
           date="2026-12-22T10:00:00+00:00", device="cpu")  # trained on the CPU: not in the headline
    metrics, config = _teacher("054_softball", {h: 1.0 for h in train}, "ball", **curriculum)
    _write(d, "ball", "teacher_eval", metrics | {"success_rule": "forced_lift"}, config)  # the official test only
    results, skipped = load_results(d)
    row = build_tables(results, skipped)["headline"].row("state teacher", "crossdex")
    assert row["objects"] == "2 of YCB-5 (no 006_mustard_bottle, 031_spoon, 065-j_cups)"
    # 30 in a row: the mug alone (shadow pooled over seeds 0.4), one of five objects
    assert row["train avg"] == f"{(0.4 + 0.6 + 0.4 + 0.2) / 4:.3f}{TRAIN_STAR} (1/5)"
    assert row["unseen avg"] == "0.500* (1/5)"
    # the official test: the mug (0.425 over its hands) and the softball (1.0)
    assert row["train avg, official test"] == f"{(0.425 + 1.0) / 2:.3f}{TRAIN_STAR} (2/5)"
    # ... and from the official start: the one mug run scored so
    assert row["train avg, official test and start"] == f"{(0.3 + 0.6 + 0.4 + 0.2) / 4:.3f}{TRAIN_STAR} (1/5)"
    assert row["paper train / unseen"] == "0.892 / 0.482 (YCB-5)"
    assert row["recipe"] == "start states 0.5, arm_action cartesian"
    assert "seed 0/1" in row["protocol"] and "64 envs" not in row["protocol"]
    raw = build_tables(results, skipped)["headline"].row("state teacher", "mt_raw_a")
    assert (raw["objects"], raw["train avg"], raw["paper train / unseen"]) == ("—", NOT_RUN, "—")


def test_a_run_of_a_named_recipe_reads_the_recipes_name(tmp_path):
    from crossdex.rl.config import load_recipe

    recipe = load_recipe("grasp-curriculum")
    d = tmp_path / "results"
    d.mkdir()
    _write(d, "named", "teacher_eval", *_teacher("025_mug", {"shadow": 0.9}, "n", env_overrides=recipe["env"],
                                                 scene_overrides=recipe["scene"], ppo_overrides=recipe["ppo"],
                                                 recipe="grasp-curriculum"))
    changed = {**recipe["env"], "start_state_fraction": 0.75}  # not the recipe any more: its settings, listed
    _write(d, "changed", "teacher_eval", *_teacher("031_spoon", {"shadow": 0.1}, "c", env_overrides=changed))
    results, skipped = load_results(d)
    main = build_tables(results, skipped)["main"]
    assert main.row("state teacher", "crossdex", "025_mug")["recipe"] == "grasp-curriculum"
    assert main.row("state teacher", "crossdex", "031_spoon")["recipe"].startswith("start states 0.75, stages ")


def _scripted(obj: str, succeeded: dict, scene: dict | None = None, **config) -> tuple[dict, dict]:
    per_hand = {h: {"succeeded": s, "highest_com_z": [0.6] * len(s)} for h, s in succeeded.items()}
    return ({"object": obj, "set_backs": [0.02, 0.04], "per_hand": per_hand},
            {"object": obj, "above_com": [0.13, 0.05, 0.35], "action_noise": 0.0, "scene_overrides": scene or {},
             **config})


def test_scripted_grasps_get_a_row_per_setup_from_its_newest_file(tmp_path):
    d = tmp_path / "results"
    d.mkdir()
    _write(d, "s-old", "scripted_grasp", *_scripted("025_mug", {"shadow": [False, False]}),
           date="2026-12-19T10:00:00+00:00", device="cpu")  # the same setup, older code: superseded
    _write(d, "s-new", "scripted_grasp", *_scripted("025_mug", {"shadow": [True, False], "allegro": [True, True]}),
           device="cpu")
    _write(d, "s-elliptic", "scripted_grasp",
           *_scripted("025_mug", {"shadow": [True, True]}, scene={"cone": "elliptic"}), device="cpu")
    _write(d, "s-pinch", "scripted_grasp",  # older files lack approach and hand pose: top and power
           *_scripted("031_spoon", {"ability": [False, True]}, approach="top", hand_pose="pinch"), device="cpu")
    results, skipped = load_results(d)
    tables = build_tables(results, skipped)
    t = tables["scripted"]
    assert len(t.rows) == 3 and t.columns[6:10] == ["shadow", "allegro", "ability", "file"]
    mug = t.row("025_mug", "top, power", "0.13 / 0.05 / 0.35", "0.02, 0.04", "none", "default")
    assert (mug["shadow"], mug["allegro"], mug["ability"], mug["file"]) == ("1/2", "2/2", "—", "s-new.json")
    assert t.row("025_mug", "top, power", "0.13 / 0.05 / 0.35", "0.02, 0.04", "none", "cone elliptic")["shadow"] == "2/2"
    assert t.row("031_spoon", "top, pinch")["ability"] == "1/2"
    with pytest.raises(KeyError):  # every scripted result is covered by the table
        tables["other"].row("scripted_grasp")


def test_a_hands_own_set_back_makes_its_own_scripted_row_and_is_named(tmp_path):
    d = tmp_path / "results"
    d.mkdir()
    before, config = _scripted("025_mug", {"svh": [False, False]})
    _write(d, "s-before", "scripted_grasp", before, config, date="2026-12-19T10:00:00+00:00", device="cpu")
    after, config = _scripted("025_mug", {"svh": [True, False]})
    after["hand_grasp_set_back"] = {"svh": 0.04, "shadow": 0.0}
    _write(d, "s-after", "scripted_grasp", after, config, device="cpu")
    results, skipped = load_results(d)
    t = build_tables(results, skipped)["scripted"]
    assert len(t.rows) == 2
    assert t.row("025_mug", "top, power", "0.13 / 0.05 / 0.35", "0.02, 0.04")["svh"] == "0/2"
    assert t.row("025_mug", "top, power", "0.13 / 0.05 / 0.35", "0.02, 0.04 (svh +0.04)")["svh"] == "1/2"
    side, config = _scripted("006_mustard_bottle", {"svh": [False, False]}, approach="side")
    side["hand_grasp_set_back"] = {"svh": 0.04}  # as files before GraspScript.hand_set_back recorded it
    _write(d, "s-side", "scripted_grasp", side, config, device="cpu")
    results, skipped = load_results(d)
    t = build_tables(results, skipped)["scripted"]
    assert t.row("006_mustard_bottle", "side, power", "0.13 / 0.05 / 0.35", "0.02, 0.04")["svh"] == "0/2"


def test_a_smaller_later_evaluation_of_a_checkpoint_does_not_replace_a_fuller_one(tmp_path):
    """A run scored with 256 episodes on the GPU, then its checkpoint checked on the CPU with 64: the 256 count; a
    later checkpoint of the run (more iterations) counts whatever its episodes."""
    d = tmp_path / "results"
    d.mkdir()
    metrics, config = _teacher("025_mug", {"shadow": 0.9, "leap": 0.6}, "g")
    _write(d, "gpu-run", "teacher_eval", metrics | {"episodes_per_hand": 256}, config)
    _write(d, "cpu-check", "teacher_eval", metrics | {"episodes_per_hand": 64, "success": {"shadow": 0.7}}, config,
           date="2026-12-25T10:00:00+00:00", device="cpu")
    row = build_tables(*load_results(d))["main"].row("state teacher", "crossdex", "025_mug")
    assert row["shadow"] == "0.900"
    later = metrics | {"episodes_per_hand": 16, "iterations": metrics["iterations"] + 50, "success": {"shadow": 0.5}}
    _write(d, "resumed", "teacher_eval", later, config, date="2026-12-26T10:00:00+00:00")
    row = build_tables(*load_results(d))["main"].row("state teacher", "crossdex", "025_mug")
    assert row["shadow"] == "0.500" and row["leap"] == "0.600"
