"""valgrind memcheck on a full scenario run through fmpy: no invalid access and no leak in HER.so.

Slow (a few minutes): runs only with ``HER_VALGRIND=1`` (``make check-native`` sets it), and is
skipped with the reason when valgrind is not installed. Python itself is not valgrind-clean, so only
errors with a frame in HER.so count (``--keep-debuginfo=yes`` keeps its symbols after fmpy unloads
it).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from robustness_log import record

pytestmark = pytest.mark.skipif(os.environ.get("HER_VALGRIND") != "1",
                                reason="valgrind run is slow: set HER_VALGRIND=1 (make "
                                       "check-native does)")

SCENARIO = os.environ.get("HER_VALGRIND_SCENARIO", "flat")

_DRIVER = """
import sys
from her_cosim.scenarios import get_scenario
from her_cosim.simulate import simulate
res = simulate(get_scenario(sys.argv[1]), "drtc")
print(res.end_reason, res.steps)
"""


_LEAKY = """
import ctypes, sys
from her_cosim.plant import Plant
p = Plant(instance_name="leaky")
f = p._f
comp = f["fmi2Instantiate"](b"never-freed", 1, p.model_description.guid.encode(), None,
                            ctypes.byref(p._callbacks), 0, 0)
assert comp
p.close()
print("t_end 0")
"""


def _memcheck(tmp_path, code: str, *args: str, her_fmu) -> tuple[str, list[str]]:
    xml = tmp_path / f"memcheck{len(list(tmp_path.iterdir()))}.xml"
    env = {**os.environ, "PYTHONMALLOC": "malloc", "HER_FMU": str(her_fmu)}
    env.pop("LD_PRELOAD", None)
    proc = subprocess.run(
        ["valgrind", "--tool=memcheck", "--leak-check=full", "--show-leak-kinds=definite,possible",
         "--keep-debuginfo=yes", "--xml=yes", f"--xml-file={xml}", sys.executable, "-c", code,
         *args],
        capture_output=True, text=True, timeout=1800, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout, _her_errors(str(xml))


def _her_errors(xml_path: str) -> list[str]:
    root = ET.parse(xml_path).getroot()
    found = []
    for err in root.iter("error"):
        objs = [(f.findtext("obj") or "") for f in err.iter("frame")]
        if any(o.endswith("/HER.so") for o in objs):
            what = err.findtext("kind", "") + ": " + (err.findtext("what")
                                                      or err.findtext("xwhat/text") or "")
            fns = [f.findtext("fn") or "?" for f in err.iter("frame")][:6]
            found.append(what + " at " + " < ".join(fns))
    return found


def test_scenario_run_is_valgrind_clean(her_fmu, tmp_path):
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (apt-get install valgrind; make check-native "
                    "installs it)")
    # Positive control: an instance that is never freed must show up as a leak in HER.so.
    _, leaks = _memcheck(tmp_path, _LEAKY, her_fmu=her_fmu)
    assert any("Leak" in e for e in leaks), "valgrind did not attribute a known leak to HER.so"
    stdout, errors = _memcheck(tmp_path, _DRIVER, SCENARIO, her_fmu=her_fmu)
    end_reason, steps = stdout.split()
    assert end_reason == "t_end" and int(steps) > 1000
    assert not errors, "\n".join(errors)
    record("valgrind memcheck (scenario run through fmpy)", 1,
           f"0 invalid accesses, 0 leaks in HER.so ({SCENARIO}, {steps} steps)")
