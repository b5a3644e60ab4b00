"""The binary formats' skeleton: a converter names its suffix, signature and content; claims and sniff follow."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from skillmotion_io.converters.npz_formats import NpzConverter
from skillmotion_io.converters.pkl_formats import PklConverter
from skillmotion_io.converters.safe_pickle import load_pickle
from skillmotion_io.core.errors import ConversionError


class ToyNpz(NpzConverter):
    format_id = "toy-npz"
    description = "toy"
    member_keys = frozenset({"a", "b"})
    foreign_keys = frozenset({"c"})

    def read(self, path, *, fps=None):
        raise NotImplementedError


class ToyPkl(PklConverter):
    format_id = "toy-pkl"
    description = "toy"
    loader = staticmethod(load_pickle)

    def holds(self, data):
        return isinstance(data, dict) and "q" in data

    def read(self, path, *, fps=None):
        raise NotImplementedError


def _npz(path, **arrays):
    np.savez(path, **{k: np.zeros(2) for k in arrays})
    return path


def test_an_npz_format_sniffs_the_arrays_it_holds_and_not_another_formats(tmp_path):
    c = ToyNpz()
    assert c.sniff(_npz(tmp_path / "ok.npz", a=1, b=1, d=1))
    assert not c.sniff(_npz(tmp_path / "short.npz", a=1))
    assert not c.sniff(_npz(tmp_path / "other.npz", a=1, b=1, c=1))
    upper = tmp_path / "OK.NPZ"
    upper.write_bytes((tmp_path / "ok.npz").read_bytes())
    renamed = tmp_path / "ok.bin"
    renamed.write_bytes((tmp_path / "ok.npz").read_bytes())
    # sniff wants the exact suffix; claims takes any case, or the zip's leading bytes
    assert not c.sniff(upper) and c.claims(upper, b"")
    assert not c.sniff(renamed) and c.claims(renamed, renamed.read_bytes()[:512])
    assert not c.claims(tmp_path / "x.csv", b"q,w,e")


def test_a_pickle_format_sniffs_what_its_loader_loads(tmp_path):
    c = ToyPkl()
    good, bad, cut = tmp_path / "good.pkl", tmp_path / "bad.pkl", tmp_path / "cut.pkl"
    good.write_bytes(pickle.dumps({"q": [1.0]}, protocol=4))
    bad.write_bytes(pickle.dumps({"r": [1.0]}, protocol=4))
    cut.write_bytes(good.read_bytes()[:10])
    assert c.sniff(good) and not c.sniff(bad) and not c.sniff(cut)
    assert c.load(good) == {"q": [1.0]}
    assert c.claims(cut, cut.read_bytes())  # a damaged pickle is still claimed, so reported as failed
    with pytest.raises(ConversionError, match="unreadable pickle"):
        c.load(cut)
