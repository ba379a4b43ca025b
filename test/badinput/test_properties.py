"""Property-based bad input (hypothesis): any value anywhere in a rig file or run config, any bytes as a YAML
file, any scalar of a params file.  A loader either accepts (and then every quantity is finite and inside its
stated range) or raises ConfigError with one line; nothing else escapes.  Derandomized, so a run is reproducible.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from msbs_core.errors import ConfigError
from msbs_core.rig.rig_file import LIMITS, load_rig_spec
from msbs_core.sim.run_config import RANGES, load_run_config
from msbs_core.yaml_input import load_yaml
from msbs_ros.launch.params_file import rcl_scalar
from msbs_testing.badinput import RIG

SETTINGS = settings(max_examples=200, deadline=None, derandomize=True, database=None)

scalars = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**400, 10**400),
                    st.text(max_size=12), st.none(), st.booleans(),
                    st.sampled_from(['1e300 m', '5 A', '-0 mm', '1e-300', '.nan', '20 A', '1 T']))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.text(max_size=6), inner, max_size=3), max_leaves=8)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


RIG_PATHS = [p for p in _paths(RIG) if p]
SIM = yaml.safe_load(open(load_run_config().source).read())
SIM_PATHS = [p for p in _paths(SIM) if p]


def _replace(doc, path, value):
    out = copy.deepcopy(doc)
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _one_line(err: ConfigError) -> None:
    assert '\n' not in str(err) and len(str(err)) < 600, str(err)


@SETTINGS
@given(path=st.sampled_from(RIG_PATHS), value=values)
def test_rig_file_accepts_only_plausible_values(tmp_path_factory, path, value):
    f = tmp_path_factory.mktemp('rig') / 'rig.yaml'
    f.write_text(yaml.safe_dump(_replace(RIG, path, value)))
    try:
        spec = load_rig_spec(f)
    except ConfigError as err:
        _one_line(err)
        return
    lo, hi, _ = LIMITS['position']
    for c in spec.coils:
        assert LIMITS['coil_radius'][0] <= c.radius <= LIMITS['coil_radius'][1]
        assert np.all(np.isfinite(c.center)) and np.all((lo <= c.center) & (c.center <= hi))
        assert math.isclose(float(np.linalg.norm(c.axis)), 1.0) and 1 <= c.turns <= LIMITS['turns'][1]
    for m in (*spec.magnets, *spec.model_magnets):
        assert 0 <= m.inner_diameter < m.outer_diameter <= LIMITS['diameter'][1]
        assert abs(m.remanence) <= LIMITS['remanence'][1] and np.all(np.abs(m.center) <= hi)
    assert 0 < spec.mass <= LIMITS['mass'][1] and np.all(np.isfinite(spec.inertia))
    assert 1 <= spec.stacked_layers <= LIMITS['stacked_layers'][1] and isinstance(spec.notes, str)


@SETTINGS
@given(path=st.sampled_from(SIM_PATHS), value=values)
def test_run_config_accepts_only_plausible_values(tmp_path_factory, path, value):
    f = tmp_path_factory.mktemp('sim') / 'sim.yaml'
    f.write_text(yaml.safe_dump(_replace(SIM, path, value)))
    try:
        cfg = load_run_config(f)
    except ConfigError as err:
        _one_line(err)
        return
    for dotted, (lo, hi, open_low) in RANGES.items():
        node = cfg.doc
        for part in dotted.split('.'):
            node = node[part] if node is not None else None
        if node is None:
            continue
        numbers = [v for axis in node.values() for v in axis] if isinstance(node, dict) else (
            node if isinstance(node, list) else [node])
        for v in numbers:
            assert isinstance(v, float) and lo <= v <= hi and not (open_low and v == lo), (dotted, v)


@SETTINGS
@given(data=st.binary(max_size=300))
def test_any_bytes_are_loaded_or_refused_in_one_line(tmp_path_factory, data):
    f = tmp_path_factory.mktemp('bytes') / 'x.yaml'
    f.write_bytes(data)
    try:
        load_yaml(f)
    except ConfigError as err:
        _one_line(err)


@SETTINGS
@given(text=st.text(max_size=30), quoted=st.booleans())
def test_rcl_scalar_always_types(text, quoted):
    value = rcl_scalar(text, quoted)
    assert type(value) in (bool, int, float, str)
    if quoted:
        assert value == text


documents = st.recursive(st.one_of(st.floats(allow_nan=False), st.integers(-10**30, 10**30), st.text(max_size=8),
                                   st.none(), st.booleans()),
                         lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
                             st.one_of(st.text(max_size=6), st.integers(-5, 5), st.booleans()), inner, max_size=4),
                         max_leaves=20)


@SETTINGS
@given(doc=documents, flow=st.booleans())
def test_fast_reader_equals_the_safe_loader(doc, flow):
    """The event-stream reader of yaml_input constructs what PyYAML's safe loader constructs."""
    from msbs_core.yaml_input import _Loader, parse_yaml

    text = yaml.safe_dump(doc, default_flow_style=flow)
    assert parse_yaml(text) == yaml.load(text, Loader=_Loader) == doc


def test_fast_reader_equals_the_safe_loader_on_the_shipped_files():
    from msbs_core.paths import config_dir
    from msbs_core.yaml_input import _Loader, load_yaml

    files = [*config_dir().glob('*.yaml'), *(config_dir() / 'params').glob('*.yaml')]
    assert len(files) >= 8
    for f in files:
        assert load_yaml(f) == yaml.load(f.read_text(), Loader=_Loader), f
