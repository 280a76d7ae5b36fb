"""What campaign.json records of paths: the stored reference relative to the packages' folder
(the same string in a checkout and in an installed wheel), the command by its program name."""

from pathlib import Path

from validation import campaign


def test_the_stored_reference_is_recorded_relative_to_the_packages():
    assert campaign.recorded_path(campaign.DEFAULT_REFERENCE) == "validation/cases/silo/reference"
    depth20 = campaign.CASE_DIR / "reference_depth20"
    assert campaign.recorded_path(depth20) == "validation/cases/silo/reference_depth20"


def test_a_reference_elsewhere_is_recorded_by_its_absolute_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert campaign.recorded_path("my_reference") == str(tmp_path / "my_reference")


def test_the_command_names_its_program_not_its_path():
    main = str(Path(campaign.__file__).resolve().parents[1] / "wcmps" / "__main__.py")
    assert campaign.recorded_command([main, "campaign", "--l0", "0.006"]) == "wcmps campaign --l0 0.006"
    assert campaign.recorded_command(["/opt/venv/bin/wcmps", "campaign"]) == "wcmps campaign"
    assert campaign.recorded_command(["/usr/lib/python3/site-packages/wcmps/cli.py", "validate", "silo"]) == \
        "wcmps validate silo"
    assert campaign.recorded_command(["/home/someone/bin/pytest", "-q"]) == "pytest -q"
    assert campaign.recorded_command([]) == ""
