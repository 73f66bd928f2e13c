"""HER.fmu inside an fmu_manipulation_toolbox container (another FMI importer, written in C) gives
the
same outputs as HER.fmu alone."""

from __future__ import annotations

import shutil

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from conftest import H2

fmt = pytest.importorskip("fmu_manipulation_toolbox.assembly")

pytestmark = pytest.mark.container


@pytest.fixture(scope="module")
def container_fmu(her_fmu, tmp_path_factory):
    """``container.fmu`` holding HER.fmu, its inputs and outputs exposed under their own names."""
    work = tmp_path_factory.mktemp("container")
    shutil.copy(her_fmu, work / "HER.fmu")
    node = fmt.AssemblyNode("container.fmu", step_size=H2, auto_link=False, auto_input=True,
                            auto_output=True)
    node.add_fmu("HER.fmu")
    node.make_fmu(work)
    path = work / "container.fmu"
    assert path.is_file()
    return path


def _inputs(t_end):
    return np.array([(0.0, 70.0, 50.0), (t_end, 70.0, 50.0)],
                    dtype=[("time", np.float64), ("T1", np.float64), ("T2", np.float64)])


def test_container_is_valid_and_exposes_the_ports(container_fmu, her_fmu):
    assert validate_fmu(str(container_fmu)) == []
    inner = fmpy.read_model_description(str(her_fmu))
    outer = {v.name: v for v in fmpy.read_model_description(str(container_fmu)).modelVariables}
    for v in inner.modelVariables:
        if v.causality in ("input", "output"):
            assert v.name in outer and outer[v.name].causality == v.causality, v.name


def test_container_gives_the_same_outputs(container_fmu, her_fmu):
    md = fmpy.read_model_description(str(her_fmu))
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    common = dict(stop_time=1.0, step_size=H2, output_interval=H2, input=_inputs(1.0), output=outs)
    alone = fmpy.simulate_fmu(str(her_fmu), **common)
    wrapped = fmpy.simulate_fmu(str(container_fmu), **common)
    assert len(alone) == len(wrapped)
    np.testing.assert_array_equal(wrapped["time"], alone["time"])
    moved = alone["x"][-1] - alone["x"][0]
    assert moved > 0.1  # the drive went somewhere
    for name in outs:
        np.testing.assert_array_equal(wrapped[name], alone[name], err_msg=name)
