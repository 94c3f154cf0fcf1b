"""needle_plant.lockstep.TickBuffer: pairing by stamp, the grid, re-sends, the window."""

from __future__ import annotations

import pytest

from needle_plant.lockstep import (
    DUPLICATE,
    OFF_GRID,
    OLD,
    STORED,
    TOO_FAR,
    LoopOutput,
    TickBuffer,
)
from needle_plant.ticks import TickError

DT = 10_000_000


def test_inputs_pair_by_stamp_and_done_forgets_the_past() -> None:
    buf = TickBuffer(DT, ('joints', 'estimate'))
    assert buf.put('joints', 0, 'j0') == STORED
    assert buf.put('joints', DT, 'j1') == STORED
    assert buf.common('joints', 'estimate') == []
    assert buf.put('estimate', 0, 'e0') == STORED
    assert buf.common('joints', 'estimate') == [0]
    buf.done(0)
    assert buf.last_ns == 0 and buf.stamps('joints') == [DT] and buf.stamps('estimate') == []
    assert buf.get('joints', DT) == 'j1' and buf.get('estimate', 0, 'none') == 'none'


def test_resends_late_and_second_values_are_not_stored() -> None:
    buf = TickBuffer(DT, ('joints',))
    buf.put('joints', 0, 'first')
    assert buf.put('joints', 0, 'second') == DUPLICATE
    assert buf.get('joints', 0) == 'first'  # the first valid value counts
    buf.done(0)
    assert buf.put('joints', 0, 'again') == OLD  # a re-sent tick
    assert len(buf) == 0


def test_stamps_off_the_grid_or_beyond_the_window_are_refused() -> None:
    buf = TickBuffer(DT, ('joints',), window_ticks=5)
    assert buf.put('joints', DT + 1, 'x') == OFF_GRID
    buf.done(0)
    assert buf.put('joints', 5 * DT, 'x') == STORED
    assert buf.put('joints', 6 * DT, 'x') == TOO_FAR
    assert buf.check(2 * DT) is None


def test_before_the_first_tick_one_window_of_stamps_per_kind() -> None:
    buf = TickBuffer(DT, ('image',), window_ticks=3)
    # a replayed bag may start anywhere on the grid
    assert [buf.put('image', (1000 + k) * DT, k) for k in range(4)] == [STORED] * 3 + [TOO_FAR]
    assert len(buf) == 3


@pytest.mark.parametrize(('dt', 'window'), [(0, 10), (DT, 0)])
def test_bad_configuration_is_refused(dt: int, window: int) -> None:
    with pytest.raises(TickError):
        TickBuffer(dt, ('a',), window_ticks=window)


def test_store_names_refused_stamps_and_drops_old_ones_silently() -> None:
    buf = TickBuffer(DT, ('joints',), window_ticks=2)
    out = LoopOutput()
    assert buf.store('joints', 0, 'j0', out, '/needle/joint_states')
    buf.done(0)
    assert not buf.store('joints', 0, 'again', out, '/needle/joint_states')  # old: silent
    assert not buf.store('joints', 5, 'x', out, '/needle/joint_states')
    assert not buf.store('joints', 3 * DT, 'x', out, '/needle/joint_states')
    assert out.refused == [
        ('/needle/joint_states', f'stamp 5 ns is off grid (tick grid {DT} ns, last tick 0)'),
        (
            '/needle/joint_states',
            f'stamp {3 * DT} ns is too far (tick grid {DT} ns, last tick 0)',
        ),
    ]
    assert not out.resend
