"""The typed-card machinery (g2tr_belief.cards) the likelihood and noise cards are built with."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from g2tr_belief.cards import (
    CardError,
    Spec,
    build,
    count,
    number,
    parameters,
    probability,
    read_params,
    spec,
)
from g2tr_belief.likelihoods import DetectorCard, EventTimeCard


@dataclass(frozen=True, slots=True)
class Toy:
    name: str = "toy"  # not a parameter: no range declared
    sigma: float = number(2.0, hi=10)
    p: float = probability(0.5)
    n: int = count(3, hi=9)


def test_parameters_and_specs_come_from_the_fields() -> None:
    assert parameters(Toy) == ("sigma", "p", "n")
    assert spec(Toy, "sigma") == Spec(0.0, 10.0, False)
    assert spec(Toy, "p") == Spec(0.0, 1.0, False)
    assert spec(Toy, "n") == Spec(1.0, 9.0, True)
    assert spec(DetectorCard, "n_labels") == Spec(1.0, math.inf, True)
    assert spec(EventTimeCard, "sigma_s") == Spec(0.0, math.inf, False)


def test_build_overrides_only_what_it_names() -> None:
    base = Toy(sigma=4.0)
    t = build(Toy, {"p": 0.25, "n": 4.0, "note": "ignored"}, base)
    assert t == Toy(sigma=4.0, p=0.25, n=4) and isinstance(t.n, int)
    assert build(Toy, {"sigma": {"value": 1, "source": "x"}}) == Toy(sigma=1.0)


@pytest.mark.parametrize(("d", "path", "msg"), [
    ({"p": 1.5}, "t.p", r"expected a probability in \[0, 1\], got 1\.5"),
    ({"sigma": 11}, "t.sigma", r"expected a number in \[0, 10\], got 11"),
    ({"sigma": -1}, "t.sigma", r"expected a number in \[0, 10\], got -1"),
    ({"n": 2.5}, "t.n", r"expected a whole number in \[1, 9\], got 2\.5"),
    ({"n": True}, "t.n", r"expected a finite number, got True"),
    ({"p": float("nan")}, "t.p", r"expected a finite number, got nan"),
    ({"q": 1}, "t.q", r"unknown parameter \(known: sigma, p, n\)"),
    ({"p": {"value": 2, "source": "s"}}, "t.p.value", r"expected a probability"),
])
def test_errors_name_file_and_json_path(d: dict, path: str, msg: str) -> None:
    with pytest.raises(CardError, match=f"^f\\.json: {path}: {msg}") as e:
        build(Toy, d, file="f.json", path="t")
    assert (e.value.file, e.value.path) == ("f.json", path)


def test_read_params_with_provenance_required() -> None:
    d = {"sigma": {"value": 1.0, "source": "paper, Table 2"},
         "p": {"value": 0.3, "source": "assumed"}, "n": {"value": 2, "source": "assumed"}}
    got = read_params(Toy, d, path="$.parameters", complete=True, require_source=True,
                      overrides={"p": 0.9})
    assert got.values == {"sigma": 1.0, "p": 0.9, "n": 2}
    assert got.provenance == {"sigma": "paper, Table 2", "p": "assumed", "n": "assumed"}
    with pytest.raises(CardError, match=r"\$\.parameters\.n: missing parameter"):
        read_params(Toy, {k: d[k] for k in ("sigma", "p")}, path="$.parameters", complete=True)
    with pytest.raises(CardError, match=r"\$\.parameters\.p: expected \{\"value\""):
        read_params(Toy, {**d, "p": 0.3}, path="$.parameters", require_source=True)
    with pytest.raises(CardError, match=r"\$\.parameters\.p\.source: expected the figure"):
        read_params(Toy, {**d, "p": {"value": 0.3, "source": " "}}, path="$.parameters",
                    require_source=True)


def test_caller_error_class() -> None:
    class Mine(ValueError):
        pass

    with pytest.raises(Mine, match=r"^x t\.p expected a probability"):
        build(Toy, {"p": 3}, file="x", path="t", error=lambda r, f, p: Mine(f"{f} {p} {r}"))
