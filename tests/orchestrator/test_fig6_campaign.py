"""The campaign's Fig. 6 files (orchestrator/fig6.py CampaignFig6): each drawn once,
from the first trial of its test in trial order that finished ok, as soon as every
trial before it is done, whatever order the trials finish in."""
from pathlib import Path

import pytest

from cfmmr.orchestrator import fig6


@pytest.fixture
def drawn(monkeypatch):
    calls = []

    def write(run_dir, out_path, times=fig6.FIG6_TIMES, title=None):
        calls.append((Path(run_dir).name, Path(out_path).name, title))
        return Path(out_path)

    monkeypatch.setattr(fig6, "write_fig6", write)
    return calls


def _res(key, status="ok"):
    test, trial = key.split("-")
    return {"key": key, "group": test, "status": status, "seed": int(trial.removeprefix("trial")),
            "out_dir": f"/runs/{key}"}


KEYS = [f"test{n}-trial{k}" for n in (1, 2, 7) for k in (1, 2, 3)]
GROUPS = {k: k.split("-")[0] for k in KEYS}


def test_each_figure_waits_for_the_trials_before_its_choice(tmp_path, drawn):
    figures = fig6.CampaignFig6(tmp_path, KEYS, GROUPS)
    # trial 3 and 2 of test 7 finish before trial 1: nothing is decided yet
    figures.on_result(_res("test7-trial3"))
    figures.on_result(_res("test7-trial2"))
    figures.on_result(_res("test2-trial1"))
    figures.close()                                   # wait for any drawing
    assert drawn == []
    figures = fig6.CampaignFig6(tmp_path, KEYS, GROUPS)
    for key in ("test7-trial3", "test7-trial2", "test1-trial2"):
        figures.on_result(_res(key))
    figures.on_result(_res("test7-trial1", "failed"))    # decides test 7: trial 2
    figures.on_result(_res("test1-trial1"))              # decides test 1: trial 1
    figures.on_result(_res("test1-trial3"))
    figures.close([_res(k) for k in KEYS])
    assert sorted(drawn) == [
        ("test1-trial1", "fig6_carpet.png", "Table I test 1, carpet, trial 1"),
        ("test7-trial2", "fig6_sand_rock.png", "Table I test 7, sand_rock, trial 2"),
    ]


def test_a_resumed_campaign_draws_from_the_results_it_loaded(tmp_path, drawn):
    figures = fig6.CampaignFig6(tmp_path, KEYS, GROUPS)
    # only test 1's trial 3 ran now; the others were loaded from the folder
    figures.on_result(_res("test1-trial3"))
    assert drawn == []
    figures.close([_res("test1-trial1", "failed"), _res("test1-trial2"), _res("test1-trial3")]
                  + [_res(f"test7-trial{k}", "failed") for k in (1, 2, 3)])
    # test 7 has no ok trial: no sand-and-rock figure
    assert drawn == [("test1-trial2", "fig6_carpet.png", "Table I test 1, carpet, trial 2")]


def test_a_drawing_error_reaches_close(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no display")

    monkeypatch.setattr(fig6, "write_fig6", broken)
    figures = fig6.CampaignFig6(tmp_path, KEYS, GROUPS)
    figures.on_result(_res("test1-trial1"))
    with pytest.raises(RuntimeError, match="no display"):
        figures.close([_res(k) for k in KEYS])
