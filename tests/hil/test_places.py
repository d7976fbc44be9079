"""hil.scale.places and its keeper without a bus: bad input named, no traceback."""

from __future__ import annotations

import argparse
import socket

import pytest

from hil.scale.keeper import parse_filter
from hil.scale.places import PlaceError, PlaceLease, lease_from_args


def test_place_filters() -> None:
    assert parse_filter("tag=forcehil") == {"tag": "forcehil"}
    assert parse_filter("tag=forcehil, site=lab2") == {"tag": "forcehil", "site": "lab2"}
    for bad in ("forcehil", "tag=", "=x", "tag=a,,"):
        with pytest.raises(ValueError, match="KEY=VALUE"):
            parse_filter(bad)


def test_place_and_places_together_are_refused() -> None:
    ns = argparse.Namespace(place=["rig-a"], places="tag=forcehil", coordinator=None, wait=0)
    with pytest.raises(PlaceError, match="give one of them"):
        lease_from_args(ns)
    assert lease_from_args(argparse.Namespace(place=None, places=None)) is None


def test_no_coordinator_is_named() -> None:
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(PlaceError) as e, PlaceLease(f"127.0.0.1:{port}", ["rig-a"], None, 0.0):
        pass
    assert f"--coordinator 127.0.0.1:{port}: no labgrid coordinator answers there" in str(e.value)
