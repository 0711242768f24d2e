"""The pad's request validation (no server, no JAX): every field checked, limits of the file loaders."""

import json

import numpy as np
import pytest

from jaxcalli.pad.protocol import MAX_BODY_BYTES, MAX_CHARACTERS, PadRequestError, parse_plan_request, strokes_document
from jaxcalli.sources import load_json
from jaxcalli.strokes import MAX_POINTS, MAX_STROKES

FRAME = {"width": 1000, "height": 1000, "y_down": True}


def stroke(n=5, t0=0.0, pointer="pen"):
    x = np.linspace(100, 900, n)
    return {
        "points": np.stack([x, 0.5 * x], 1).tolist(),
        "t": (t0 + np.arange(n) / 60).tolist(),
        "pressure": None if pointer == "mouse" else np.linspace(0.1, 0.9, n).tolist(),
        "pointer": pointer,
    }


def request(*chars, options=None):
    doc = {"characters": list(chars) or [{"name": "a", "strokes": [stroke()], "frame": FRAME}]}
    if options is not None:
        doc["options"] = options
    return json.dumps(doc).encode()


def refused(body, *words, status=400):
    with pytest.raises(PadRequestError) as e:
        parse_plan_request(body)
    assert e.value.status == status
    for w in words:
        assert w in str(e.value), str(e.value)
    return str(e.value)


def test_a_good_request_becomes_characters_and_the_file_document():
    chars = [
        {"name": "光", "strokes": [stroke(), stroke(3, 1.0, "mouse")], "frame": FRAME},
        {"name": "b-2_x", "strokes": [stroke(1, 0.0, "touch")]},
    ]
    req = parse_plan_request(request(*chars, options={"box": 0.5, "resegment": False, "max_accel": None}))
    assert [c.name for c in req.characters] == ["光", "b-2_x"]
    assert req.options == {"box": 0.5, "resegment": False, "max_accel": None}
    assert req.characters[0].strokes[1].pressure is None
    np.testing.assert_array_equal(req.characters[0].strokes[0].points, chars[0]["strokes"][0]["points"])
    # the saved document reads back with the file loader, pointers kept alongside
    doc = req.documents[0]
    assert [s["pointer"] for s in doc["strokes"]] == ["pen", "mouse"]
    back = load_json(json.dumps(doc).encode())
    assert back.name == "光" and back.frame.width == 1000 and back.frame.y_down
    np.testing.assert_array_equal(back.strokes[0].t, chars[0]["strokes"][0]["t"])
    np.testing.assert_array_equal(back.strokes[0].pressure, chars[0]["strokes"][0]["pressure"])
    assert "frame" not in req.documents[1]


def test_equal_requests_have_equal_keys_and_any_change_changes_it():
    a, b = parse_plan_request(request()), parse_plan_request(request())
    assert a.key == b.key
    assert parse_plan_request(request(options={"box": 0.5})).key != a.key
    other = {"name": "a", "strokes": [stroke(6)], "frame": FRAME}
    assert parse_plan_request(request(other)).key != a.key


@pytest.mark.parametrize(
    "body, words",
    [
        (b"{", ["not valid JSON"]),
        (b"\xff\xfe", ["not UTF-8"]),
        (b"[" * 100_000 + b"]" * 100_000, ["JSON"]),
        (b'{"characters": NaN}', ["NaN", "finite"]),
        (b'{"characters": []}', ["at least one character"]),
        (b'{"characters": [], "extra": 1}', ["unknown field 'extra'"]),
        (b"[]", ["must be a JSON object"]),
    ],
)
def test_malformed_bodies_are_refused(body, words):
    refused(body, *words)


def test_oversized_body_is_413():
    refused(b" " * (MAX_BODY_BYTES + 1), "limit", status=413)


@pytest.mark.parametrize("name", ["../evil", "a/b", "..", ".", "", "a b", "x\\y", "C:", "a\x00", "é" * 65, 7, None])
def test_names_that_are_not_plain_file_stems_are_refused(name):
    refused(request({"name": name, "strokes": [stroke()]}), "character 0")


def test_decomposed_unicode_names_are_refused_rather_than_silently_renamed():
    refused(request({"name": "e\u0301", "strokes": [stroke()]}), "cannot be a file name")


def test_duplicate_names_in_one_request_are_refused():
    c = {"name": "a", "strokes": [stroke()]}
    refused(request(c, c), "used twice")


def test_stroke_and_point_limits_are_the_file_loaders():
    many = {"name": "a", "strokes": [{"points": [[1, 1]]}] * (MAX_STROKES + 1)}
    refused(request(many), str(MAX_STROKES))
    big = {"name": "a", "strokes": [{"points": [[1, 1]] * (MAX_POINTS // 2 + 1)}] * 2}
    refused(request(big), str(MAX_POINTS))
    refused(request(*({"name": f"c{i}", "strokes": [stroke()]} for i in range(MAX_CHARACTERS + 1))), "limit")


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"points": []}, ["empty"]),
        ({"points": [[1, "2"]]}, ["must be a number"]),
        ({"points": [[1, 2, 3]]}, ["expected [x, y]"]),
        ({"points": [[1, 2], [3, 4]], "t": [0.1, 0.1]}, ["increase strictly"]),
        ({"points": [[1, 2], [3, 4]], "t": [0.0]}, ["shape"]),
        ({"points": [[1, 2]], "pressure": [1.5]}, ["not in [0, 1]"]),
        ({"points": [[1, 2]], "pressure": [0.5], "pointer": "mouse"}, ["mouse stroke has no pressure"]),
        ({"points": [[1, 2]], "pointer": "laser"}, ["pointer must be one of"]),
        ({"points": [[1e300, 2]]}, ["exceed"]),
        ({"points": [[1, 2]], "colour": "red"}, ["unknown field 'colour'"]),
        ("stroke", ["must be a JSON object"]),
    ],
)
def test_every_stroke_field_is_checked(bad, words):
    refused(request({"name": "a", "strokes": [stroke(), bad]}), "stroke 1", *words)


@pytest.mark.parametrize("frame", [{"width": -1, "height": 1}, {"width": 1}, {"width": 1, "height": 1, "y_down": "yes"}])
def test_bad_frames_are_refused(frame):
    refused(request({"name": "a", "strokes": [stroke()], "frame": frame}), "frame")


@pytest.mark.parametrize(
    "options, words",
    [
        ({"box": 100}, ["options.box", "0.05 to 5"]),
        ({"box": True}, ["options.box"]),
        ({"writing_speed": "fast"}, ["options.writing_speed"]),
        ({"writing_speed": 0}, ["options.writing_speed"]),
        ({"max_accel": -1}, ["options.max_accel"]),
        ({"resegment": "yes"}, ["options.resegment", "true or false"]),
        ({"w_g": 1}, ["unknown field 'w_g'"]),
        ([], ["options must be a JSON object"]),
    ],
)
def test_every_option_is_checked(options, words):
    refused(request(options=options), *words)


def test_strokes_document_keeps_missing_times_and_pressure_as_null():
    req = parse_plan_request(request({"name": "a", "strokes": [{"points": [[1, 2], [3, 4]]}]}))
    doc = strokes_document(req.characters[0])
    assert doc["strokes"] == [{"points": [[1.0, 2.0], [3.0, 4.0]], "t": None, "pressure": None}]
