"""The README's results blocks come from the code: `make results` writes them, and the quick
block is recomputed here from the settings it records (a stale block fails)."""

from __future__ import annotations

from pathlib import Path

import pytest

from needle_bringup import results

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'
DOC = ROOT / 'docs' / 'realism.md'


def test_the_realism_doc_table_is_the_one_the_code_has():
    text = DOC.read_text('utf8')
    assert results.update_realism_doc(text) == text, 'run `make results` (docs/realism.md)'


def test_every_lab_parameter_is_a_declared_node_parameter_with_a_source():
    from needle_bringup.realism import LAB, lab_parameters
    from needle_plant.params import PARAMETERS as PLANT
    from needle_plant.params import validate as validate_plant
    from needle_tracker.params import TRACKER_PARAMETERS, validate_tracker

    tables = {'needle_plant': PLANT, 'needle_tracker': TRACKER_PARAMETERS}
    for e in LAB:
        assert e.name in tables[e.node], (e.node, e.name)
        assert e.kind in ('literature', 'derived', 'assumed', 'calibrated'), e
        assert len(e.source) > 20, e
    calibrated = {e.name for e in LAB if e.kind == 'calibrated'}
    assert calibrated == set()  # nothing is fitted to the tables it is judged on
    for setup in ('fallahi', 'rucker'):
        nodes = lab_parameters(setup)
        validate_plant(nodes['needle_plant'])
        validate_tracker(nodes['needle_tracker'])


def test_the_quick_results_block_matches_the_code():
    text = README.read_text('utf8')
    settings = results.block_settings(text, 'quick')
    assert settings is not None, 'README has no results:quick block: run `make results`'
    assert settings == results.QUICK
    body = results.block_body(text, 'quick')
    fresh = results.render(results.compute(settings, workers=2))
    assert body == fresh, 'README results:quick block is stale: run `make results`'


def test_the_full_block_records_the_acceptance_settings():
    text = README.read_text('utf8')
    assert results.block_settings(text, 'full') == results.FULL
    body = results.block_body(text, 'full')
    assert body is not None and '**Fallahi Table 2**' in body


@pytest.mark.parametrize('name', ['quick', 'full'])
def test_replace_block_is_idempotent(name):
    text = 'intro\n'
    once = results.replace_block(text, name, {'a': 1}, 'body\n')
    assert results.replace_block(once, name, {'a': 1}, 'body\n') == once
    assert results.block_body(once, name) == 'body\n'
    assert results.block_settings(once, name) == {'a': 1}


def test_the_ultrasound_block_records_its_settings_and_every_row():
    text = README.read_text('utf8')
    assert results.block_settings(text, 'ultrasound') == results.ULTRASOUND
    body = results.block_body(text, 'ultrasound')
    assert body is not None
    rows = [line for line in body.splitlines() if line.startswith('| ') and '---' not in line]
    assert len(rows) == 1 + 6  # the header, then x and y of the three cases
    assert 'Detection rate' in body
