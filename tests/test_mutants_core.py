"""replay/core behaviour the docs promise and the fast unit tests left unchecked (found by
mutmut, docs/testing.md): the record comparison of --check/--diff, the field markings, the
stacked geometry against the scalar one, parameter declarations and their messages, and
the schema files. Expected values are worked by hand or by numpy from the definitions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from replay.core import geometry as g
from replay.core import records as r
from replay.core import schemas
from replay.core.errors import ConfigError
from replay.core.field import FIELDS, SPL2011, SPL2020
from replay.core.outputs import first_difference
from replay.core.params import Range, declaration, param, table, validate


# ------------------------------------------------------------------ first_difference (--check, --diff)
def _decision(**kw):
    base = dict(frame=3, state="patrol", action="walk", reason="x", head=r.HeadCommand(mode="track", yaw_rad=0.1),
                walk=r.WalkCommand(forward_mm=1.0, left_mm=2.0, turn_rad=0.0))
    base.update(kw)
    return r.GoalieDecision(**base)


def test_first_difference_of_equal_records_is_none():
    assert first_difference(_decision(), _decision()) is None
    assert first_difference(float("nan"), float("nan")) is None      # the same bits
    assert first_difference([1, [2.0]], [1, [2.0]]) is None


def test_first_difference_names_the_dotted_path_of_a_nested_field():
    a, b = _decision(), _decision(head=r.HeadCommand(mode="track", yaw_rad=0.2))
    assert first_difference(a, b) == ("head.yaw_rad", 0.1, 0.2)
    assert first_difference(a, _decision(walk=r.WalkCommand(forward_mm=1.0, left_mm=2.5, turn_rad=0.0))) == \
        ("walk.left_mm", 2.0, 2.5)
    assert first_difference(a, _decision(state="defend", action="sit")) == ("state", "patrol", "defend")


def test_first_difference_indexes_lists_and_compares_lengths():
    m1 = r.ModeEstimate(x=[1.0, 2.0, 3.0, 4.0], cov=[[1.0, 0.0], [0.0, 1.0]])
    m2 = r.ModeEstimate(x=[1.0, 2.0, 3.0, 5.0], cov=[[1.0, 0.0], [0.0, 1.0]])
    assert first_difference(m1, m2) == ("x[3]", 4.0, 5.0)
    m3 = r.ModeEstimate(x=[1.0, 2.0, 3.0, 4.0], cov=[[1.0, 0.0], [0.0, 2.0]])
    assert first_difference(m1, m3) == ("cov[1][1]", 1.0, 2.0)
    assert first_difference({"c": [1]}, {"c": [1, 2]}) == ("c", [1], [1, 2])
    assert first_difference([1], [1, 2]) == ("(record)", [1], [1, 2])
    assert first_difference([1, 2], [1, 3]) == ("[1]", 2, 3)


def test_first_difference_is_bit_for_bit_and_type_exact():
    assert first_difference(-0.0, 0.0) == ("(record)", -0.0, 0.0)
    assert first_difference({"x": 1}, {"x": 1.0}) == ("x", 1, 1.0)
    assert first_difference(1, 2) == ("(record)", 1, 2)
    assert first_difference("a", "b", "p") == ("p", "a", "b")
    assert first_difference(0.5, 0.25, "w") == ("w", 0.5, 0.25)


def test_first_difference_is_exact_about_containers_too():
    assert first_difference((1, 2), [1, 2]) == ("(record)", (1, 2), [1, 2])


def test_first_difference_sees_keys_missing_on_either_side_in_order():
    assert first_difference({"a": 1, "b": 2}, {"a": 1}) == ("b", 2, None)
    assert first_difference({"a": 1}, {"a": 1, "z": 0, "b": 2}) == ("z", None, 0)
    assert first_difference({"a": {"b": 1}}, {"a": {"b": 1, "c": 2}}) == ("a.c", None, 2)
    assert first_difference({"a": 1}, [1]) == ("(record)", {"a": 1}, [1])


# ------------------------------------------------------------------ the field markings
def test_spl2011_lines_are_the_reports_field():
    lines = SPL2011.lines()
    assert SPL2011.goal_x_mm == -3000.0 and FIELDS["spl2011"] is SPL2011 and FIELDS["spl2020"] is SPL2020
    assert lines[0] == [(-3000.0, -2000.0), (3000.0, -2000.0), (3000.0, 2000.0), (-3000.0, 2000.0), (-3000.0, -2000.0)]
    assert lines[1] == [(0.0, -2000.0), (0.0, 2000.0)]
    assert lines[2] == [(-3000.0, -1100.0), (-2400.0, -1100.0), (-2400.0, 1100.0), (-3000.0, 1100.0)]   # our box
    assert lines[3] == [(-3000.0, -700.0), (-3500.0, -700.0), (-3500.0, 700.0), (-3000.0, 700.0)]       # our goal
    assert lines[4] == [(3000.0, -1100.0), (2400.0, -1100.0), (2400.0, 1100.0), (3000.0, 1100.0)]
    assert lines[5] == [(3000.0, -700.0), (3500.0, -700.0), (3500.0, 700.0), (3000.0, 700.0)]
    circle = lines[6]
    assert len(lines) == 7 and len(circle) == 49
    for i, (x, y) in enumerate(circle):
        assert (x, y) == pytest.approx((600.0 * math.cos(i * math.pi / 24), 600.0 * math.sin(i * math.pi / 24)),
                                       abs=1e-9)


def test_spl2020_lines_scale_with_the_field():
    lines = SPL2020.lines()
    assert lines[0][2] == (4500.0, 3000.0) and lines[2][1] == (-3900.0, -1100.0)
    assert lines[6][12] == pytest.approx((0.0, 750.0), abs=1e-9)


# ------------------------------------------------------------------ stacked geometry = scalar geometry
TH = np.array([0.0, 0.3, -2.0, 3.1])
V = np.array([[1.0, 0.0], [2.0, -1.0], [-3.0, 4.0], [0.5, 0.25]])


def test_rotation_many_is_the_counter_clockwise_matrix():
    R = g.rotation_many(TH)
    assert R.shape == (4, 2, 2)
    for k, t in enumerate(TH):
        np.testing.assert_allclose(R[k], [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]], rtol=0, atol=1e-15)


def test_stacked_versions_agree_with_the_scalar_ones_for_any_input_dtype():
    th32, v32 = TH.astype(np.float32), V.astype(np.float32)
    rot = g.rotate_many(th32, v32)
    pose = np.column_stack([V[:, 0] * 100, V[:, 1] * 100, TH]).astype(np.float32)
    fld = g.to_field_many(pose, v32)
    pol = g.polar_to_xy_many(v32[:, 0], th32)
    for k in range(4):
        t, x, y = float(th32[k]), float(v32[k, 0]), float(v32[k, 1])
        assert tuple(rot[k]) == pytest.approx(g.rotate(x, y, t), rel=1e-13, abs=1e-13)
        assert tuple(fld[k]) == pytest.approx(g.to_field(x, y, float(pose[k, 0]), float(pose[k, 1]), float(pose[k, 2])),
                                              rel=1e-13, abs=1e-12)
        assert tuple(pol[k]) == pytest.approx(g.polar_to_xy(x, t), rel=1e-13, abs=1e-13)
    assert rot.dtype == fld.dtype == pol.dtype == np.float64
    cov = np.array([[[4.0, 1.0], [1.0, 2.0]]] * 4, dtype=np.float32)
    rc = g.rotate_cov_many(th32, cov)
    assert rc.dtype == np.float64
    for k in range(4):
        Rk = np.array([[math.cos(float(th32[k])), -math.sin(float(th32[k]))],
                       [math.sin(float(th32[k])), math.cos(float(th32[k]))]])
        np.testing.assert_allclose(rc[k], Rk @ np.array([[4.0, 1.0], [1.0, 2.0]]) @ Rk.T, rtol=1e-13, atol=1e-13)


def test_to_field_many_with_several_points_per_pose():
    pose = np.array([[100.0, -50.0, 0.5], [0.0, 0.0, -1.0]])
    rel = np.array([[[1.0, 2.0], [3.0, -4.0], [0.0, 0.0]], [[5.0, 0.0], [0.0, 5.0], [-1.0, -1.0]]])
    out = g.to_field_many(pose, rel)
    assert out.shape == (2, 3, 2)
    for i in range(2):
        for j in range(3):
            assert tuple(out[i, j]) == pytest.approx(g.to_field(*rel[i, j], *pose[i]), abs=1e-12)


def test_xy_to_polar():
    assert g.xy_to_polar(3.0, -4.0) == (5.0, math.atan2(-4.0, 3.0))


# ------------------------------------------------------------------ parameter declarations
def test_param_declares_default_range_and_cite_for_validate_and_table():
    @dataclasses.dataclass(frozen=True)
    class Knobs:
        a: float = param(2.0, gt=0.0, le=5.0, cite="(ours) a")
        b: float = param(1.0, ge=1.0, lt=3.0, cite="§1.2 b 1.0")
        c: str = param("x", choices=("x", "y"), cite="(ours) c")
        d: str = param("p,q", subset=["p", "q", "r"], cite="(ours) d")
        e: bool = param(True, cite="(ours) e")

    k = Knobs()
    assert (k.a, k.b, k.c, k.d, k.e) == (2.0, 1.0, "x", "p,q", True)
    assert declaration(Knobs, "a").range == Range(gt=0.0, le=5.0) and declaration(Knobs, "a").cite == "(ours) a"
    assert declaration(Knobs, "b").range == Range(ge=1.0, lt=3.0)
    assert declaration(Knobs, "c").range == Range(choices=("x", "y"))
    assert declaration(Knobs, "d").range == Range(subset=("p", "q", "r"))
    assert declaration(Knobs, "e").range == Range()
    assert table(Knobs, "s") == [("s.a", 2.0, "> 0 and <= 5", "(ours) a"), ("s.b", 1.0, ">= 1 and < 3", "§1.2 b 1.0"),
                                 ("s.c", "x", "one of x, y", "(ours) c"),
                                 ("s.d", "p,q", "comma-separated, each one of p, q, r", "(ours) d"),
                                 ("s.e", True, "any finite value", "(ours) e")]
    assert [row[0] for row in table(Knobs)] == ["a", "b", "c", "d", "e"]
    validate(k, "s")
    for bad, msg in [(dict(a=0.0), "s.a = 0.0 is out of range: allowed > 0 and <= 5"),
                     (dict(a=5.5), "s.a = 5.5 is out of range"), (dict(b=3.0), "s.b = 3.0 is out of range"),
                     (dict(b=0.9), "s.b = 0.9 is out of range"), (dict(c="z"), "allowed one of x, y"),
                     (dict(d="p,s"), "allowed comma-separated, each one of p, q, r")]:
        with pytest.raises(ConfigError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            validate(dataclasses.replace(k, **bad), "s")
    with pytest.raises(ValueError) as e:
        param(1.0, cite="")
    assert str(e.value) == "every parameter cites a report section or says (ours)"


@pytest.mark.parametrize("rng, text", [
    (Range(ge=0.0), ">= 0"), (Range(le=2.5), "<= 2.5"), (Range(lt=1e6), "< 1e+06"), (Range(gt=-2.0), "> -2"),
    (Range(), "any finite value"), (Range(gt=0.0, lt=1.0), "> 0 and < 1"), (Range(choices=("a",)), "one of a"),
])
def test_range_text(rng, text):
    assert rng.text() == text


def test_table_without_a_section_uses_bare_names():
    from filters.config import FilterConfig
    rows = table(FilterConfig)
    # in declaration order: ``preset`` is a label, not a param; ``model`` (dual | imm) comes first
    assert rows[0] == ("model", "dual", "one of dual, imm", declaration(FilterConfig, "model").cite)
    assert rows[1] == ("ukf_alpha", 1.0, ">= 0.001 and <= 10", declaration(FilterConfig, "ukf_alpha").cite)
    assert all("." not in key for key, *_ in rows)
    assert [k for k, *_ in table(FilterConfig, "filters")[:2]] == ["filters.model", "filters.ukf_alpha"]


# ------------------------------------------------------------------ schema files
def test_write_schema_files_creates_missing_parents(tmp_path):
    out = tmp_path / "a" / "b"
    paths = schemas.write_schema_files(out)
    assert [p.name for p in paths] == [f"{r.schema_name(t)}.json" for t in r.ALL_TYPES]
    for p, t in zip(paths, r.ALL_TYPES):
        assert p.parent == out and p.read_bytes() == schemas.schema_bytes(t) + b"\n"


def test_validate_type_errors_name_the_key_and_the_expectation():
    @dataclasses.dataclass(frozen=True)
    class K:
        n: int = param(3, ge=1, le=9, cite="(ours) n")
        f: float = param(1.0, gt=0.0, cite="(ours) f")
        s: str = param("x", choices=("x", "y"), cite="(ours) s")
        t: bool = param(False, cite="(ours) t")

    cases = [(dict(t=1), "t = 1: must be true or false"), (dict(f="2"), "f = '2': must be a number (> 0)"),
             (dict(f=True), "f = True: must be a number (> 0)"), (dict(n=2.0), "n = 2.0: must be a whole number (>= 1 and <= 9)"),
             (dict(s=3), "s = 3: must be a string (one of x, y)"), (dict(f=math.inf), "f = inf: must be finite (> 0)")]
    for bad, msg in cases:
        with pytest.raises(ConfigError) as e:
            validate(dataclasses.replace(K(), **bad))
        assert str(e.value) == msg
    with pytest.raises(ConfigError) as e:
        validate(dataclasses.replace(K(), n=0))
    assert str(e.value) == "n = 0 is out of range: allowed >= 1 and <= 9"


def test_range_check_edges():
    assert not Range(ge=0.0).check(math.nan) and not Range().check(math.inf)
    assert not Range(lt=1.0).check(1.0) and Range(lt=1.0).check(0.999)
    assert Range().check("anything") and Range().check(True)
    assert Range(choices=("a", "b")).check("b") and not Range(choices=("a", "b")).check("c")
    assert Range(subset=("a", "b")).check("a,,b") and not Range(subset=("a", "b")).check("a,c")


# ------------------------------------------------------------------ more: float64 out, long values cut, raw values
# A numpy float wider than float64 (x86's 80-bit long double) would otherwise carry through
# the arithmetic and come out as long double: the stacked functions convert their inputs.
# Kills geometry rotate_many 8, 10; to_field_many 8, 10; rotate_cov_many 4, 6; polar_to_xy_many 3, 5
# (on a platform whose long double is float64 the dtype check cannot tell, the values still hold).
def test_stacked_geometry_computes_in_float64_even_from_long_double_input():
    q = np.pi / 2
    v = np.array([[1.0, 2.0], [3.0, -1.0]], dtype=np.longdouble)
    rot = g.rotate_many(np.array([q, np.pi]), v)
    assert rot.dtype == np.float64 and rot.shape == (2, 2)
    np.testing.assert_allclose(rot, [[-2.0, 1.0], [-3.0, 1.0]], rtol=0, atol=1e-12)   # +90 deg, 180 deg
    pose = np.array([[100.0, -50.0, q], [0.0, 0.0, 0.0]])
    fld = g.to_field_many(pose, v)
    assert fld.dtype == np.float64
    np.testing.assert_allclose(fld, [[100.0 - 2.0, -50.0 + 1.0], [3.0, -1.0]], rtol=0, atol=1e-12)
    fld3 = g.to_field_many(pose, np.stack([v, -v], 1))                                # (N, K, 2)
    assert fld3.dtype == np.float64 and fld3.shape == (2, 2, 2)
    np.testing.assert_allclose(fld3[0, 1], [100.0 + 2.0, -50.0 - 1.0], rtol=0, atol=1e-12)
    cov = np.array([[[4.0, 1.0], [1.0, 2.0]]] * 2, dtype=np.longdouble)
    rc = g.rotate_cov_many(np.array([q, 0.0]), cov)
    assert rc.dtype == np.float64
    # R(90) C R(90)^T swaps the variances and negates the covariance
    np.testing.assert_allclose(rc, [[[2.0, -1.0], [-1.0, 4.0]], [[4.0, 1.0], [1.0, 2.0]]], rtol=0, atol=1e-12)
    pol = g.polar_to_xy_many(np.array([2.0, 3.0], dtype=np.longdouble), np.array([q, np.pi]))
    assert pol.dtype == np.float64
    np.testing.assert_allclose(pol, [[0.0, 2.0], [-3.0, 0.0]], rtol=0, atol=1e-12)
    empty = np.empty((0, 2), dtype=np.longdouble)
    assert g.rotate_many(np.empty(0), empty).shape == (0, 2) and g.rotation_many(np.empty(0)).shape == (0, 2, 2)
    assert g.polar_to_xy_many(np.empty(0, dtype=np.longdouble), np.empty(0)).dtype == np.float64


# Kills params._show 4, 5, 6, 7: a value's repr is shown whole up to 40 characters, beyond
# that its first 20 characters and its length.
def test_a_long_value_in_a_config_message_is_cut_to_20_characters_and_its_length():
    @dataclasses.dataclass(frozen=True)
    class K:
        s: str = param("x", choices=("x", "y"), cite="(ours) s")
        n: float = param(1.0, le=5.0, cite="(ours) n")

    def message(**bad):
        with pytest.raises(ConfigError) as e:
            validate(dataclasses.replace(K(), **bad))
        return str(e.value)

    forty = "a" * 38                                   # repr with its quotes: 40 characters
    assert message(s=forty) == f"s = '{forty}' is out of range: allowed one of x, y"
    assert message(s="b" * 39) == "s = '" + "b" * 19 + "...(41 characters) is out of range: allowed one of x, y"
    # the docstring's case: an int of 1e308 has 309 digits
    assert message(n=10 ** 308) == "n = 1" + "0" * 19 + "...(309 characters) is out of range: allowed <= 5"


# Kills outputs._plain 2: only records (msgspec structs) are turned into plain values; raw
# values are compared as they are, type-exact (msgspec would make bytes base64 text, a set a list).
def test_first_difference_compares_raw_values_as_they_are():
    assert first_difference(b"ab", "YWI=") == ("(record)", b"ab", "YWI=")
    assert first_difference({1, 2}, [1, 2]) == ("(record)", {1, 2}, [1, 2])
    assert first_difference(b"a", b"b", "data") == ("data", b"a", b"b")


# ------------------------------------------------------------------ RobotPose: the covariance is 3x3
# Kills records.RobotPose.__post_init__ 1 (or -> and: three rows of the wrong length, or the wrong
# number of rows of three, must each be refused) and 8 (the message lists at most 4 row lengths).
@pytest.mark.parametrize("cov, text", [
    ([[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]], "cov must be 3x3, not 3 rows of [3, 2, 3]"),
    ([[1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "cov must be 3x3, not 3 rows of [2, 3, 3]"),
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0, 0.0]], "cov must be 3x3, not 3 rows of [3, 3, 4]"),
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "cov must be 3x3, not 2 rows of [3, 3]"),
    ([[1.0, 0.0, 0.0, 0.0]] * 4, "cov must be 3x3, not 4 rows of [4, 4, 4, 4]"),
    ([[0.0] * n for n in (1, 2, 3, 4, 5, 6)], "cov must be 3x3, not 6 rows of [1, 2, 3, 4]"),
])
def test_a_robot_pose_refuses_a_covariance_that_is_not_3x3(cov, text):
    with pytest.raises(ValueError) as e:
        r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=cov)
    assert str(e.value) == text
    assert r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[1.0, 0.0, 0.0]] * 3).cov == [[1.0, 0.0, 0.0]] * 3
