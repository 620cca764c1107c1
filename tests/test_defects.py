"""``SPHFDM_DEFECTS`` accepts only the documented defect names (``core.defects``): a misspelt name
ran clean while the user believed a defect injected, and a garbage name poisoned nothing visibly.
``active_set`` is the validated set (what the CLI reports and the store key holds).
"""
import pytest
from sphfdm.core import defects
from sphfdm.core.problem import ProblemError
from sphfdm.studies import cli


def test_active_set_is_the_validated_names(monkeypatch):
    monkeypatch.delenv(defects.ENV, raising=False)
    assert defects.active_set() == frozenset()
    monkeypatch.setenv(defects.ENV, " robin-sign, ,cn-as-be,")
    assert defects.active_set() == frozenset({"robin-sign", "cn-as-be"})
    assert defects.active("robin-sign") and not defects.active("stefan-speed")


def test_an_unknown_name_is_one_line_naming_the_known_ones(monkeypatch):
    monkeypatch.setenv(defects.ENV, "robin-sign,garbage,robin_sign\n\x1b[31m")
    with pytest.raises(defects.DefectError) as err:
        defects.active_set()
    text = str(err.value)
    assert "\n" not in text and "\x1b" not in text  # the user's text is escaped (repr)
    assert "unknown defects 'garbage', 'robin_sign\\n\\x1b[31m'" in text
    assert all(name in text for name in defects.KNOWN)
    with pytest.raises(defects.DefectError):  # the solvers' question is validated too
        defects.active("robin-sign")
    assert isinstance(err.value, ProblemError)  # the CLI's one-line error


def test_a_run_with_an_unknown_defect_is_refused(monkeypatch, capsys):
    """The issue's reproduction with a garbage name: exit 2, one line, nothing run."""
    monkeypatch.setenv(defects.ENV, "garbage")
    assert cli.main(["run", "robin-1d", "--n", "11"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "Traceback" not in err
    assert err.splitlines()[-1].startswith("sphfdm: error: SPHFDM_DEFECTS: unknown defect 'garbage' (known: ")
