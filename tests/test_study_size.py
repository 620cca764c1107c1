"""Study size is bounded before it is built: ``load_study_file`` counts cases x methods x option
combinations x levels first and refuses more than ``max_runs`` (default ``MAX_RUNS``) with the
count and the flag that raises it. Without the check, a 13 KB study file sweeping 10^8
combinations built every one of them (a MemoryError).
"""
import time

import pytest
from sphfdm.studies import cli
from sphfdm.studies.suites import MAX_RUNS, StudyError, load_study_file

SMALL = 'cases = ["dirichlet-1d"]\nmethods = ["sph-fdm"]\nlevels = [11, 21]\n[options]\nkappa = [1.2, 1.5]\n'


def huge_study() -> str:
    """A study file of under 3 KB (the issue's was 13 KB) sweeping 10^8 option combinations
    (4 options of 100 values)."""
    values = {"kappa": [round(1.1 + i * 0.01, 2) for i in range(100)], "seed": list(range(100)),
              "jitter": [round(i * 0.001, 3) for i in range(100)],
              "laplacian": ["eq5", "eq4", "fatehi"] * 33 + ["eq5"]}
    lines = ['cases = ["robin-2d"]', 'methods = ["sph-fdm"]', "levels = [17]", "[options]"]
    lines += [f"{key} = {value!r}".replace("'", '"') for key, value in values.items()]
    return "\n".join(lines) + "\n"


def test_a_huge_sweep_is_refused_before_it_is_built(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_text(huge_study())
    assert path.stat().st_size < 13_000
    start = time.monotonic()
    with pytest.raises(StudyError, match=r"sweeps up to 100,000,000 runs .* over the limit of 10,000 runs "
                                         r"\(raise it with --max-runs N\)"):
        load_study_file(path)
    assert time.monotonic() - start < 5
    assert cli.main(["study", "--study-file", str(path), "--store", str(tmp_path / "S")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "100,000,000 runs" in err and "Traceback" not in err


def test_max_runs_is_the_limit(tmp_path):
    """SMALL is 1 x 1 x 2 x 2 = 4 runs: refused at max_runs = 3, built at 4."""
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    with pytest.raises(StudyError, match=r"up to 4 runs \(1 case\(s\) x 1 method\(s\) x 2 option combination\(s\) "
                                         r"x 2 level\(s\)\), over the limit of 3 runs"):
        load_study_file(path, max_runs=3)
    assert len(load_study_file(path, max_runs=4).runs) == 4


def test_the_builtin_study_file_is_within_the_default():
    """studies/disorder.toml (1 080 runs, the largest study file of the project) loads."""
    assert MAX_RUNS >= 10_000
    from sphfdm.studies.suites import disorder_suite
    assert len(disorder_suite().runs) == 1080


def test_the_max_runs_flag_sets_the_limit(tmp_path, capsys):
    """``study --max-runs N`` reaches ``load_study_file``: SMALL (4 runs) is refused at 3, in one
    line, before any run or store is made."""
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    assert cli.main(["study", "--study-file", str(path), "--store", str(tmp_path / "S"), "--max-runs", "3"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "over the limit of 3 runs" in err
    assert not (tmp_path / "S").exists()
