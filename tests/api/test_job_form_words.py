"""Launch forms in coach words: every parameter of a coach's job kind has a title that is not its code
name, a unit when it has one, one line of help, words for each choice, and the scientist's own
description kept (``x-detail``); the advanced ones are marked to fold."""

from __future__ import annotations

import re

CODE_LIKE = re.compile(r"(_|\bId\b| S$| Hz$| Mps$|Params)")


def test_job_kinds_name_parameters_in_coach_words(client, admin_headers) -> None:
    kinds = {
        k["kind"]: k
        for k in client.get("/api/v1/job-kinds", headers=admin_headers).json()
    }
    for kind in ("simulation", "baseline_build", "dtw_compare", "pole_analysis"):
        props = kinds[kind]["params_schema"]["properties"]
        for name, prop in props.items():
            title = prop.get("title", "")
            auto = name.replace("_", " ").title()
            plain = " " not in auto  # "Name", "Signal": already words
            assert title and (title != auto or plain) and not CODE_LIKE.search(title), (
                kind,
                name,
                title,
            )
            assert prop.get("description"), (kind, name)
            assert (
                len(prop["description"]) <= 110 and "\n" not in prop["description"]
            ), (kind, name)
            if "enum" in prop:
                assert set(prop["x-choices"]) == {str(v) for v in prop["enum"]}, (
                    kind,
                    name,
                )
            unit = prop.get("x-unit")
            if unit:
                assert f"({unit})" not in title, (kind, name)  # the form adds "(unit)" itself
    pole = kinds["pole_analysis"]["params_schema"]["properties"]
    assert pole["pole_length"]["x-unit"] == "m" and not pole["pole_length"].get(
        "x-advanced"
    )
    assert (
        pole["button_offset_s"]["x-unit"] == "s"
        and pole["button_offset_s"]["x-advanced"] is True
    )
    assert "overrides the taps" in pole["button_offset_s"]["x-detail"]
    sim = kinds["simulation"]["params_schema"]["properties"]
    assert sim["sweep"]["x-advanced"] is True and not sim["strokes"].get("x-advanced")
    # the words change nothing of what is accepted
    assert kinds["simulation"]["defaults"]["strokes"] == 30
