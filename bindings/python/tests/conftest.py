"""Shared fixtures: the repository's data folder and the CIGRE DCS3 case."""

import pathlib

import pytest

import hvdcflow

ROOT = pathlib.Path(__file__).resolve().parents[3]
DATA = ROOT / "data"


@pytest.fixture(scope="session")
def data():
    return DATA


@pytest.fixture(scope="session")
def dcs3():
    return hvdcflow.load_case(DATA / "cigre_dcs3.toml")
