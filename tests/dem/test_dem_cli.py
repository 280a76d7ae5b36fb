"""The ``wcmps dem`` entry point, without running LIGGGHTS."""

from dem_reference.pipeline import main


def test_dry_run_of_the_default_silo_writes_the_full_input(tmp_path, capsys):
    out = tmp_path / "silo"
    assert main(["--default-silo", "--out", str(out), "--dry-run"]) == 0
    script = (out / "in.silo").read_text()
    assert "processors * 1 1" in script
    assert "particles_in_region 249237 region insertion" in script
    assert "fix discharge all massflow/mesh mesh counting_plane vec_side 0.0 0.0 -1.0 " \
           "count once delete_atoms yes" in script
    assert script.count("thermo_modify lost ignore") == script.count("thermo_style")
    assert "timestep 9.61538461538e-06" in script
    for mesh in ("bed_closed.stl", "bed_open.stl", "plug.stl", "counting_plane.stl"):
        assert (out / mesh).read_text().startswith("solid ")
    assert '"particle_count_target": 249237' in capsys.readouterr().out


def test_a_scene_without_a_loader_is_a_one_line_error(tmp_path, capsys):
    assert main(["scene.toml", "--out", str(tmp_path / "x")]) == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and error.startswith("error: no scene loader")


def test_a_scene_loader_is_called_with_the_path(tmp_path):
    seen = []

    def loader(path):
        seen.append(path)
        raise ValueError("stop here")

    assert main([str(tmp_path / "silo.toml"), "--out", str(tmp_path / "x")],
                setup_loader=loader) == 1
    assert seen == [tmp_path / "silo.toml"]


def test_threads_is_the_rank_count_under_the_other_subcommands_name():
    from argparse import Namespace

    from dem_reference.pipeline import ranks_from

    assert ranks_from(Namespace(ranks=None, threads=3)) == 3
    assert ranks_from(Namespace(ranks=4, threads=None)) == 4
    assert ranks_from(Namespace(ranks=2, threads=2)) == 2
    assert ranks_from(Namespace(ranks=None, threads=None)) is None  # then the scene's [dem] ranks
