"""The kernel layouts (src/dcmimu/_kernels/layout.py): declared once, packed once, documented."""

import pathlib

import numpy as np

from dcmimu import Params
from dcmimu import params as P
from dcmimu._kernels import dcm as K
from dcmimu._kernels import layout as L
from dcmimu.filter import _config

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Params fields that set the initial state, not a configuration slot.
INITIAL_STATE_FIELDS = {"x0", "p_dcm2_init", "p_bias2_init"}


def test_slots_are_contiguous_and_distinct():
    offs = sorted((L.STATE_OFFSETS[name], size, name) for name, size, _ in L.STATE)
    pos = 0
    for off, size, name in offs:
        assert off == pos and size > 0, name
        pos += size
    assert pos == L.ST_LEN == K.ST_LEN
    assert len({row[0] for row in L.CONFIG}) == L.CFG_LEN == K.CFG_LEN
    # x = (c, b, k) is one block, as the generic correction x += K y assumes
    assert (K.I_B, K.I_K) == (K.I_C + 3, K.I_C + 6)
    # the record holds the longer (9-state) prediction
    assert dict((n, s) for n, s, _ in L.STATE)["REC"] == L.REC_LEN9


def test_every_configuration_slot_is_written_exactly_once():
    """Every Params setting (a plain field or a group's field) that configures the kernel fills
    exactly one slot; the internal slots are the only ones left to the callers; each slot
    follows its own setting."""
    settings = set(P.paths()) - INITIAL_STATE_FIELDS
    used = [row[1] for row in L.CONFIG if row[1] is not None]
    assert sorted(used) == sorted(settings), "a Params setting without a slot, or one packed twice"
    internal = [row[0] for row in L.CONFIG if row[1] is None]
    assert internal == ["INIT_ACCEL", "RECORD"]
    base = np.array(L.pack(Params().flat()))
    for k, (slot, path, how, _doc) in enumerate(L.CONFIG):
        if path is None:
            continue
        v = Params().value(path)
        if isinstance(v, bool):
            changed = Params().with_values({path: not v})
        elif isinstance(v, str):
            other = {"yaw_method": "published", "prediction": "first_order"}[path]
            changed = Params().with_values({path: other})
        elif path in ("bias_hold.fraction", "bias_hold.horizontal", "bias_hold.open_above"):  # in [0, 1]
            changed = Params().with_values({path: 0.5 * v})
        else:
            changed = Params().with_values({path: v * 1.5 + 0.1})
        diff = np.flatnonzero(np.array(L.pack(changed.flat())) != base)
        assert list(diff) == [k], f"changing Params {path} must change slot {slot} alone, changed {diff}"
    _, cfg = _config(Params(), "accel")
    assert cfg[K.C_INIT_ACCEL] == 1.0 and cfg[K.C_RECORD] == 0.0
    _, cfg = _config(Params(), "params")
    assert cfg[K.C_INIT_ACCEL] == 0.0


def test_a_group_that_is_off_packs_its_off_values():
    """None = off: the kernel sees the switch values of <Group>.OFF, whatever else."""
    needs_it = {needed: name for name, (needed, _why) in P.NEEDS.items()}  # groups refused without it
    for name, cls in P.GROUPS.items():
        cfg = Params().replace(**{name: None, **({needs_it[name]: None} if name in needs_it else {})}).to_array()
        for field, v in cls.OFF.items():
            slot = next(k for k, row in enumerate(L.CONFIG) if row[1] == f"{name}.{field}")
            assert cfg[slot] == float(v), (name, field)


def test_packing_units():
    p = Params()
    cfg = p.to_array()
    assert cfg[K.C_MOTION_BIAS_VAR] == p.motion_bias.std ** 2 and cfg[K.C_SCALE_P0] == p.gyr_scale.std ** 2
    assert cfg[K.C_YAW_ROW] == 1.0 and Params.paper().to_array()[K.C_YAW_ROW] == 0.0
    assert cfg[K.C_EXACT] == 1.0 and Params.paper().to_array()[K.C_EXACT] == 0.0


def test_triangle_positions():
    for n in (6, 9):
        iu = np.triu_indices(n)
        assert [L.tri(i, j, n) for i, j in zip(*iu)] == list(range(len(iu[0])))
        assert K.tri(n - 1, n - 1, n) == n * (n + 1) // 2 - 1


def test_docs_layout_is_current():
    assert (ROOT / "docs" / "layout.md").read_text() == L.describe(), \
        "docs/layout.md is stale: python -m dcmimu._kernels.layout > docs/layout.md"
