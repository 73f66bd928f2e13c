"""``her-cosim run ... --fmi 3`` drives the FMI 3.0 FMU with the results of the FMI 2.0 one (in
a file of its own: the CLI imports matplotlib, which aborts under the ASan preload)."""

from __future__ import annotations

import pytest

from her_cosim.fmu import fmu_path


@pytest.fixture(scope="module")
def her_fmu3():
    return fmu_path(fmi=3)


def test_run_cli_drives_the_fmi3_fmu(tmp_path, her_fmu3, capsys):
    from her_cosim.cli import main

    out2, out3 = tmp_path / "a.csv", tmp_path / "b.csv"
    for fmi, out in (("2", out2), ("3", out3)):
        assert main(["run", "flat", "--set", "t_end=1", "--fmi", fmi, "--out", str(out)]) == 0
    assert out2.read_bytes() == out3.read_bytes()
    assert main(["run", "flat", "--fmi", "4"]) == 2  # argparse: --fmi is 2 or 3
