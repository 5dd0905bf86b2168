"""The on-disk cache folder (sgdstat.cache)."""

from __future__ import annotations

import sys

import pytest

from sgdstat.cache import cache_dir


def test_cache_dir_env_wins(tmp_path, monkeypatch):
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path


@pytest.mark.skipif(sys.platform != "linux", reason="the XDG base directories are Linux's")
def test_cache_dir_default_follows_the_xdg_base_directory_spec(tmp_path, monkeypatch):
    # XDG Base Directory Specification: $XDG_CACHE_HOME, default $HOME/.cache
    monkeypatch.delenv("SGDSTAT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "sgdstat"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "sgdstat"
