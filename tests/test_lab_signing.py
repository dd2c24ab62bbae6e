"""Signed exports and `vcl verify` (issue 10): an export changed by one byte, or signed with
another server's secret, is rejected."""

from __future__ import annotations

import stat

import pytest

from vcl.cli import main
from vcl.labs.signing import load_secret, sign, verify

EXPORT = "# VCL (virtual control laboratory) export\n# lab: hw (Homework)\nt,y\n0,0\n0.01,0.5\n"


def test_the_secret_is_made_once_and_owner_only(tmp_path):
    path = tmp_path / "cfg" / "vcl" / "secret"
    first = load_secret(path)
    assert len(first) == 64 and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_secret(path) == first  # read again, never replaced
    with pytest.raises(FileNotFoundError):
        load_secret(tmp_path / "none", create=False)


def test_a_changed_byte_or_another_secret_fails(tmp_path):
    secret = load_secret(tmp_path / "s")
    signed = sign(EXPORT, secret)
    v = verify(signed, secret)
    assert v.ok and v.lab == "hw (Homework)"
    assert not verify(signed.replace("0.01,0.5", "0.01,0.6"), secret).ok
    assert not verify(signed.replace("# lab: hw", "# lab: hx"), secret).ok
    assert not verify(signed, load_secret(tmp_path / "other")).ok
    assert "no signature line" in verify(EXPORT, secret).reason


def test_vcl_verify(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VCL_SECRET_FILE", str(tmp_path / "secret"))
    good = tmp_path / "good.csv"
    good.write_text(sign(EXPORT, load_secret()), encoding="utf-8")
    bad = tmp_path / "bad.csv"
    bad.write_text(good.read_text(encoding="utf-8").replace("0,0\n", "0,0.1\n"), encoding="utf-8")
    assert main(["verify", str(good)]) == 0
    assert f"{good}: OK: unmodified since its export by this server; lab hw (Homework)" in \
        capsys.readouterr().out
    assert main(["verify", str(good), str(bad)]) == 1
    assert f"{bad}: NOT VERIFIED: the signature does not match" in capsys.readouterr().out
    monkeypatch.setenv("VCL_SECRET_FILE", str(tmp_path / "missing"))
    assert main(["verify", str(good)]) == 2
    assert "no server secret" in capsys.readouterr().err
