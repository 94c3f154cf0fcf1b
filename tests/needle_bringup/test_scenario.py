"""Scenario files of `needle run`: loading, validation through every node package, params file."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from needle_bringup.scenario import (
    DEFAULT_SCENARIO,
    NODE_SECTIONS,
    ScenarioError,
    list_scenarios,
    load_scenario,
    parse_rate,
)

SHIPPED = (
    'fallahi_case1',
    'fallahi_case2',
    'fallahi_case3',
    'rucker_phantom',
    'rucker_liver',
    'rucker_moving_target',
    'rucker_spiral',
    'rucker_helix',
)


def _doc(name: str = DEFAULT_SCENARIO) -> dict:
    return yaml.safe_load(Path(load_scenario(name).source).read_text())


def _variant(tmp_path: Path, doc: dict, name: str = 'variant'):
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_scenario(path)


def _section(doc: dict, node: str) -> dict:
    return doc.setdefault(node, {'ros__parameters': {}})['ros__parameters']


def test_every_shipped_scenario_loads_and_validates():
    assert set(SHIPPED) <= set(list_scenarios())
    for name in SHIPPED:
        sc = load_scenario(name)
        validated = sc.validate()
        assert set(validated) == set(sc.nodes)
        assert sc.description
        assert sc.paper.get('source'), name
        plant = validated['needle_plant']
        assert plant['depth_end_m'] == sc.end.depth_m
        assert plant['duration_s'] == sc.end.time_limit_s
        periods = {p['control_period_s'] for p in validated.values() if 'control_period_s' in p}
        assert len(periods) == 1 and min(periods) >= 1e-3


def test_default_is_fallahi_case1_with_the_study_parameters():
    sc = load_scenario(DEFAULT_SCENARIO)
    v = sc.validate()
    assert sc.name == 'fallahi_case1'
    assert sc.end.depth_m == pytest.approx(0.14)
    assert v['needle_tracker']['feedback'] == 'ultrasound'
    assert v['needle_plant']['misalignment_sigma_rad'] == pytest.approx(math.radians(0.5))
    assert v['needle_controller']['fallahi_pwm_smc.omega_per_s'] == pytest.approx(0.1)
    assert v['needle_controller']['fallahi_pwm_smc.eta_mps2'] == pytest.approx(5e-4)
    assert v['needle_imager']['frame_period_s'] == pytest.approx(0.05)
    assert sc.paper['x'] == [0.37, 0.4, 0.48, 1.5]


def test_rucker_phantom_target_is_table1_first_in_metres():
    from needle_planner.reachability import RUCKER_PHANTOM_TARGETS_MM

    sc = load_scenario('rucker_phantom')
    v = sc.validate()
    expected = [float(x) * 1e-3 for x in RUCKER_PHANTOM_TARGETS_MM[0]]
    assert v['needle_planner']['target_m'] == pytest.approx(expected)
    assert 'needle_imager' not in sc.nodes
    assert v['needle_tracker']['feedback'] == 'em'
    assert v['needle_controller']['rucker_smc.epsilon_rad'] == pytest.approx(math.radians(10))


def test_unknown_scenario_lists_the_available_ones():
    with pytest.raises(ScenarioError) as info:
        load_scenario('nope')
    for name in SHIPPED:
        assert name in str(info.value)
    with pytest.raises(ScenarioError, match='does not exist'):
        load_scenario('/no/such/file.yaml')


def test_unknown_section_and_unknown_parameter_are_named(tmp_path):
    doc = _doc()
    doc['needle_robot'] = {'ros__parameters': {}}
    with pytest.raises(ScenarioError, match='needle_robot'):
        _variant(tmp_path, doc)
    doc = _doc()
    _section(doc, 'needle_plant')['curvature_per_mm'] = 2.5
    with pytest.raises(ScenarioError, match='curvature_per_mm') as info:
        _variant(tmp_path, doc).validate()
    assert 'needle_plant' in str(info.value)
    doc = _doc()
    doc['/**']['ros__parameters']['no_such_thing'] = 1.0
    with pytest.raises(ScenarioError, match='no_such_thing'):
        _variant(tmp_path, doc).validate()
    doc = _doc()
    doc['needle_run']['ros__parameters']['ends'] = {}
    with pytest.raises(ScenarioError, match='ends'):
        _variant(tmp_path, doc)


def test_negative_curvature_is_refused_by_the_plant_validator(tmp_path):
    doc = _doc()
    _section(doc, 'needle_plant')['curvature_per_m'] = -2.5
    with pytest.raises(ScenarioError) as info:
        _variant(tmp_path, doc).validate()
    text = str(info.value)
    assert 'needle_plant' in text and 'curvature_per_m' in text and '-2.5' in text


def test_nan_is_refused(tmp_path):
    path = tmp_path / 'nan.yaml'
    text = Path(load_scenario(DEFAULT_SCENARIO).source).read_text()
    text = text.replace('inhomogeneity: 0.05', 'inhomogeneity: .nan')
    assert '.nan' in text
    path.write_text(text)
    with pytest.raises(ScenarioError, match='inhomogeneity') as info:
        load_scenario(path).validate()
    assert 'nan' in str(info.value).lower()


def test_unknown_controller_type_lists_the_laws(tmp_path):
    doc = _doc()
    _section(doc, 'needle_controller')['controller_type'] = 'pid'
    with pytest.raises(ScenarioError, match="'pid'") as info:
        _variant(tmp_path, doc).validate()
    assert 'rucker_smc' in str(info.value) and 'fallahi_pwm_smc' in str(info.value)


def test_unreachable_target_is_refused(tmp_path):
    doc = _doc('rucker_phantom')
    # 60 mm sideways at 20 mm depth: far outside the torus of radius 12.8 cm (Rucker eq. 6).
    _section(doc, 'needle_planner')['target_m'] = [0.06, 0.0, 0.02]
    with pytest.raises(ScenarioError) as info:
        _variant(tmp_path, doc).validate()
    assert 'needle_planner' in str(info.value)
    assert 'reach' in str(info.value).lower()


def test_frame_period_not_a_multiple_of_the_control_period(tmp_path):
    doc = _doc()
    doc['/**']['ros__parameters']['frame_period_s'] = 0.025
    doc['/**']['ros__parameters']['control_period_s'] = 0.01
    with pytest.raises(ScenarioError, match='multiple') as info:
        _variant(tmp_path, doc).validate()
    assert '0.025' in str(info.value)


def test_nodes_must_share_the_tick_grid(tmp_path):
    doc = _doc()
    _section(doc, 'needle_tracker')['control_period_s'] = 0.02
    _section(doc, 'needle_tracker')['frame_period_s'] = 0.04
    with pytest.raises(ScenarioError, match='control_period_s') as info:
        _variant(tmp_path, doc).validate()
    assert 'needle_tracker=0.02' in str(info.value)


def test_controller_needs_what_its_law_needs(tmp_path):
    doc = _doc('rucker_phantom')
    _section(doc, 'needle_tracker')['feedback'] = 'kf'
    with pytest.raises(ScenarioError, match='orientation'):
        _variant(tmp_path, doc).validate()
    doc = _doc('rucker_phantom')
    _section(doc, 'needle_planner')['target_m'] = []
    with pytest.raises(ScenarioError, match='target'):
        _variant(tmp_path, doc).validate()
    doc = _doc()
    doc['needle_run']['ros__parameters']['nodes'].remove('needle_imager')
    del doc['needle_imager']
    with pytest.raises(ScenarioError, match='needle_imager'):
        _variant(tmp_path, doc).validate()
    doc = _doc()
    doc['needle_run']['ros__parameters']['nodes'].remove('needle_planner')
    del doc['needle_planner']
    with pytest.raises(ScenarioError, match='needle_planner'):
        _variant(tmp_path, doc).validate()


def test_sections_must_not_contradict_the_run_block(tmp_path):
    doc = _doc()
    _section(doc, 'needle_plant')['depth_end_m'] = 0.1
    with pytest.raises(ScenarioError, match='depth_end_m'):
        _variant(tmp_path, doc).node_params('needle_plant')
    doc = _doc()
    doc['/**']['ros__parameters']['seed'] = 5
    with pytest.raises(ScenarioError, match='seed'):
        _variant(tmp_path, doc)


def test_overrides_reach_every_node_and_the_params_file(tmp_path):
    from rclpy_zenoh.arguments import load_params_file

    sc = load_scenario(DEFAULT_SCENARIO).with_overrides(
        seed=11, pacing='realtime', realtime_factor=2.0
    )
    v = sc.validate()
    for node in ('needle_plant', 'needle_imager', 'needle_tracker'):
        assert v[node]['seed'] == 11
    assert v['needle_plant']['pacing'] == 'realtime'
    assert v['needle_plant']['realtime_factor'] == 2.0
    path = sc.write_params_file(tmp_path / 'params.yaml')
    parsed = load_params_file(str(path))  # what the nodes read with --params-file
    assert set(parsed) == {f'/{n}' for n in sc.nodes}
    plant = parsed['/needle_plant']
    assert plant['seed'] == 11 and plant['autostart'] is False and plant['use_sim_time'] is True
    assert plant['depth_end_m'] == 0.14 and isinstance(plant['depth_end_m'], float)
    ctrl = parsed['/needle_controller']
    assert ctrl['fallahi_pwm_smc.omega_per_s'] == 0.1
    assert 'seed' not in ctrl  # the controller declares no seed
    for name in NODE_SECTIONS:
        assert f'/{name}' not in parsed or 'description' not in parsed[f'/{name}']
    with pytest.raises(ScenarioError, match='seed'):
        sc.with_overrides(seed=-1)


def test_int_written_for_a_double_becomes_a_double(tmp_path):
    doc = _doc()
    _section(doc, 'needle_planner')['depth_m'] = 0.14
    doc['needle_run']['ros__parameters']['end']['time_limit_s'] = 91
    _section(doc, 'needle_plant')['curvature_per_m'] = 2
    sc = _variant(tmp_path, doc)
    params = sc.node_params('needle_plant')
    assert isinstance(params['curvature_per_m'], float)
    assert isinstance(params['duration_s'], float)


def test_scenario_file_round_trip(tmp_path):
    sc = load_scenario('rucker_moving_target').with_overrides(seed=3)
    path = sc.write_scenario_file(tmp_path / 'scenario.yaml')
    back = load_scenario(path)
    assert back.seed == 3
    assert back.nodes == sc.nodes
    assert back.end == sc.end
    assert back.paper == sc.paper
    assert back.validate() == sc.validate()


@pytest.mark.parametrize(
    ('text', 'expected'),
    [('max', ('max', None)), ('realtime', ('realtime', 1.0)), ('2.5', ('realtime', 2.5))],
)
def test_parse_rate(text, expected):
    assert parse_rate(text) == expected


@pytest.mark.parametrize('text', ['0', '-1', 'foo', 'nan', 'inf'])
def test_parse_rate_refuses(text):
    with pytest.raises(ScenarioError, match='--rate'):
        parse_rate(text)
