"""``hybond schema --scenario``: the JSON Schema of scenario files validates every bundled one."""
import glob
import json
import os

import jsonschema
import pytest

from bondgraph.cli import main
from bondgraph.yamlio import load_yaml

SCEN = os.path.join(os.path.dirname(__file__), "..", "models", "scenarios")
FILES = sorted(glob.glob(os.path.join(SCEN, "*.yaml")))


def _plain(v):
    # the project's YAML reader (YAML 1.2 booleans: on/off stay strings) -> plain data
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


@pytest.fixture(scope="module")
def validator(tmp_path_factory):
    import io
    import contextlib

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["schema", "--scenario"]) == 0
    schema = json.loads(buf.getvalue())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_there_are_bundled_scenarios():
    assert len(FILES) >= 10


@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_every_bundled_scenario_validates(validator, path):
    doc = _plain(load_yaml(open(path, encoding="utf-8").read(), path))
    errors = [e.message for e in validator.iter_errors(doc)]
    assert errors == []


def test_schema_refuses_what_the_loader_refuses(validator):
    base = {"format": "hybond-scenario/1", "model": "m.yaml", "t_end": 1, "dt": 0.001}
    assert validator.is_valid(base)
    good = dict(base, diagnosis={"method": "rewind", "options": {"lookback": 2e-6, "persistence": 3},
                                 "scheme": "gos", "unobservable": "drop",
                                 "poles": ["-70+1j", -70], "thresholds": {"i": 0.03}})
    assert validator.is_valid(good)
    for bad in (dict(base, t_end=-1), dict(base, extra=1),
                dict(base, diagnosis={"options": {"lookbak": 1}}),
                dict(base, diagnosis={"options": {"persistence": 0}}),
                dict(base, diagnosis={"scheme": "xyz"}),
                dict(base, faults=[{"kind": "bias", "output": "i"}])):
        assert not validator.is_valid(bad), bad


def test_schema_knows_every_diagnosis_key_and_option(validator):
    from diagnosis.options import Options
    from diagnosis.settings import DIAGNOSIS_KEYS

    diag = validator.schema["properties"]["diagnosis"]
    assert set(diag["properties"]) == set(DIAGNOSIS_KEYS)
    assert set(diag["properties"]["options"]["properties"]) == set(Options.names())
