"""The composer's planner: instructions to ordered library labels, offline and through an LLM endpoint."""

from __future__ import annotations

import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from jsonschema import Draft202012Validator

from skillmotion_composer.planner import (
    PLAN_SCHEMA,
    LlmPlanner,
    OfflinePlanner,
    Plan,
    Planner,
    PlanningError,
    Vocabulary,
    make_planner,
    parse_plan_reply,
    plan_from_labels,
)
from skillmotion_io.core.errors import SkillMotionError

ENTRIES = [
    ("walk", ()), ("walk", ()), ("walk", ()), ("walk", ()),
    ("walk forward", ()), ("walk forward", ()), ("walk forward", ()),
    ("squat", ()), ("squat", ()),
    ("wave", ()), ("wave", ()), ("wave", ()),
    ("dance", ("salsa", "salsa dance")), ("dance", ("hip hop",)),
    ("kick", ()),
    ("jump", ()), ("jump", ()),
    ("stand", ()),
    ("turn left", ()),
]


@pytest.fixture
def vocab() -> Vocabulary:
    return Vocabulary.from_entries(ENTRIES)


def offline(instruction: str, vocabulary: Vocabulary) -> Plan:
    return OfflinePlanner().plan(instruction, vocabulary)


# ---------------------------------------------------------------------------------------------- vocabulary


def test_vocabulary_counts_assets_and_collects_aliases(vocab):
    assert vocab.labels["walk"] == 4 and vocab.labels["dance"] == 2 and vocab.labels["kick"] == 1
    assert vocab.aliases == {"salsa": "dance", "salsa dance": "dance", "hip hop": "dance"}


def test_vocabulary_alias_conflict_goes_to_the_label_with_more_assets():
    v = Vocabulary.from_entries([("jog", ("run",)), ("sprint", ("run",)), ("sprint", ()), ("wave", ("Wave",))])
    assert v.aliases == {"run": "sprint"}  # "Wave" normalises to the label itself: dropped


def test_vocabulary_rejects_alias_to_unknown_label():
    with pytest.raises(PlanningError, match="not a label"):
        Vocabulary(labels={"walk": 1}, aliases={"stroll": "amble"})


# ---------------------------------------------------------------------------------------------- offline


def test_comma_then_and_twice(vocab):
    plan = offline("walk forward, then squat, then wave twice", vocab)
    assert plan.labels == ["walk forward", "squat", "wave", "wave"]
    assert plan.planner == "offline"
    assert [s.match for s in plan.steps] == ["exact"] * 4
    assert plan.steps[2].phrase == "wave twice"
    assert plan.warnings == ()


def test_and_then_filler_semicolon_finally_number_times(vocab):
    plan = offline("Walk forward and then do a squat; finally wave 3 times", vocab)
    assert plan.labels == ["walk forward", "squat", "wave", "wave", "wave"]
    assert plan.steps[1].phrase == "do a squat"


@pytest.mark.parametrize("instruction, labels", [
    ("jump x2", ["jump", "jump"]),
    ("kick ×2", ["kick", "kick"]),
    ("kick×3", ["kick", "kick", "kick"]),
    ("2x jump", ["jump", "jump"]),
    ("wave three times and jump thrice", ["wave"] * 3 + ["jump"] * 3),
    ("squat once, then wave two times", ["squat", "wave", "wave"]),
    ("jump x ten", ["jump"] * 10),
    ("wave, twice", ["wave", "wave"]),
])
def test_repetitions(vocab, instruction, labels):
    assert offline(instruction, vocab).labels == labels


@pytest.mark.parametrize("instruction, labels", [
    ("stand. Next, jump afterwards kick", ["stand", "jump", "kick"]),
    ("walk followed by squat after that wave", ["walk", "squat", "wave"]),
    ("please squat and kick and jump", ["squat", "kick", "jump"]),
    ("WALK FORWARD -> Turn Left!", ["walk forward", "turn left"]),
    ("first walking forward, then squatting", ["walk forward", "squat"]),
        ("two jumps then kicks", ["jump", "kick"]),
])
def test_sequencing_phrases_case_and_punctuation(vocab, instruction, labels):
    assert offline(instruction, vocab).labels == labels


def test_alias_match_reported_as_alias(vocab):
    plan = offline("salsa dance followed by a kick", vocab)
    assert plan.labels == ["dance", "kick"]
    assert [s.match for s in plan.steps] == ["alias", "exact"]
    assert plan.steps[0].score == 1.0


def test_longest_contained_label_wins(vocab):
    plan = offline("walk forward slowly then walk around", vocab)
    assert plan.labels == ["walk forward", "walk"]
    assert plan.steps[0].alternatives == ()  # "walk" inside "walk forward" is not an ambiguity
    only_walk = Vocabulary(labels={"walk": 1, "squat": 1})
    assert offline("walk forward", only_walk).labels == ["walk"]


def test_separator_inside_an_alias_is_not_split():
    v = Vocabulary(labels={"dance": 1, "kick": 1}, aliases={"rock and roll": "dance"})
    plan = offline("rock and roll and then kick", v)
    assert plan.labels == ["dance", "kick"]
    assert plan.steps[0].match == "alias"


def test_fuzzy(vocab):
    plan = offline("sqat then wve", vocab)
    assert plan.labels == ["squat", "wave"]
    assert [s.match for s in plan.steps] == ["fuzzy", "fuzzy"]
    assert all(0.75 <= s.score < 1.0 for s in plan.steps)


def test_fuzzy_cutoff_is_honoured(vocab):
    with pytest.raises(PlanningError):
        OfflinePlanner(fuzzy_cutoff=0.95).plan("sqat", vocab)


def test_fuzzy_ambiguity_is_reported_and_tie_broken_by_assets_then_name():
    more_stomps = Vocabulary(labels={"stomp": 2, "stamp": 1, "wave": 1})
    plan = offline("stmp", more_stomps)
    assert plan.labels == ["stomp"]
    assert plan.steps[0].alternatives == ("stamp",)
    assert len(plan.warnings) == 1 and "ambiguous" in plan.warnings[0] and "'stamp'" in plan.warnings[0]
    even = Vocabulary(labels={"stomp": 1, "stamp": 1, "wave": 1})
    assert offline("stmp", even).labels == ["stamp"]  # alphabetical


def test_two_skills_in_one_phrase_are_reported(vocab):
    plan = offline("kick wave", vocab)
    assert plan.labels == ["wave"]  # three wave assets against one kick
    assert plan.steps[0].alternatives == ("kick",)
    assert plan.warnings and "kick" in plan.warnings[0]


def test_unknown_skill_lists_nearest_labels(vocab):
    with pytest.raises(PlanningError) as info:
        offline("walk forward, then do a backflip", vocab)
    err = info.value
    assert isinstance(err, SkillMotionError) and err.code == "SKM801"
    assert "backflip" in err.message and "nearest known labels" in err.message
    assert len(err.suggestions) == 3 and set(err.suggestions) <= set(vocab.labels)
    assert all(s in err.message for s in err.suggestions)


def test_unknown_skill_falls_back_to_first_labels_alphabetically(vocab):
    with pytest.raises(PlanningError) as info:
        offline("zzzzzzzzzzzz", vocab)
    assert info.value.suggestions == ("dance", "jump", "kick")


@pytest.mark.parametrize("instruction", ["", "   ", "please, the robot", "then, and then; finally"])
def test_empty_instruction(vocab, instruction):
    with pytest.raises(PlanningError, match="empty instruction"):
        offline(instruction, vocab)


@pytest.mark.parametrize("instruction, message", [
    ("twice", "repeats nothing"),
    ("wave 0 times", "repetitions"),
    ("wave twice 3 times", "several repetition"),
])
def test_bad_repetitions(vocab, instruction, message):
    with pytest.raises(PlanningError, match=message):
        offline(instruction, vocab)


def test_empty_vocabulary():
    with pytest.raises(PlanningError, match="vocabulary is empty"):
        offline("walk", Vocabulary(labels={}))


def test_plan_to_dict_is_json(vocab):
    doc = json.loads(json.dumps(offline("salsa then sqat x2", vocab).to_dict()))
    assert doc["labels"] == ["dance", "squat", "squat"]
    assert doc["planner"] == "offline"
    assert doc["steps"][0] == {"label": "dance", "phrase": "salsa", "match": "alias", "score": 1.0,
                               "alternatives": []}
    assert doc["steps"][1]["match"] == "fuzzy"


# ---------------------------------------------------------------------------------------------- given


def test_plan_from_labels(vocab):
    plan = plan_from_labels(["walk", "salsa"], vocab)
    assert plan.labels == ["walk", "dance"]
    assert [s.match for s in plan.steps] == ["given", "given"]
    assert plan.planner == "given"
    assert plan_from_labels("walk, salsa", vocab).labels == ["walk", "dance"]


def test_plan_from_labels_typo_and_unknown(vocab):
    plan = plan_from_labels(["sqat"], vocab)
    assert plan.labels == ["squat"] and plan.steps[0].match == "fuzzy" and plan.warnings
    with pytest.raises(PlanningError, match="backflip"):
        plan_from_labels(["walk", "backflip"], vocab)
    with pytest.raises(PlanningError, match="empty plan"):
        plan_from_labels([], vocab)


def test_make_planner(vocab):
    planner = make_planner("offline", fuzzy_cutoff=0.8)
    assert isinstance(planner, Planner) and planner.plan("wave", vocab).labels == ["wave"]
    with pytest.raises(PlanningError, match="offline, llm"):
        make_planner("oracle")


# ---------------------------------------------------------------------------------------------- LLM


class _Server:
    """A scripted OpenAI-compatible endpoint on 127.0.0.1 that records every request."""

    def __init__(self) -> None:
        self.replies: list[tuple[int, str]] = []
        self.requests: list[dict] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 (http.server's name)
                body = self.rfile.read(int(self.headers["Content-Length"]))
                server.requests.append({"path": self.path, "headers": dict(self.headers),
                                        "body": json.loads(body)})
                status, text = server.replies.pop(0) if server.replies else (500, "no scripted reply")
                data = text.encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()

    def reply(self, content: str) -> None:
        completion = {"id": "x", "object": "chat.completion",
                      "choices": [{"index": 0, "message": {"role": "assistant", "content": content}}]}
        self.replies.append((200, json.dumps(completion)))

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(5)


@pytest.fixture
def server(monkeypatch):
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")
    monkeypatch.setenv("no_proxy", "127.0.0.1,localhost")
    s = _Server()
    yield s
    s.close()


def _steps(*pairs: tuple[str, str]) -> str:
    return json.dumps({"steps": [{"label": label, "phrase": phrase} for label, phrase in pairs]})


def test_llm_valid_reply(server, vocab):
    server.reply(_steps(("walk forward", "walk forward"), ("squat", "squat"), ("wave", "wave"), ("wave", "wave")))
    planner = LlmPlanner(base_url=server.url + "/", model="test-model", api_key="sk-test", timeout_s=5)
    plan = planner.plan("walk forward, then squat, then wave twice", vocab)
    assert plan.labels == ["walk forward", "squat", "wave", "wave"]
    assert plan.planner == "llm" and plan.warnings == ()
    assert all(s.match == "llm" and s.score == 1.0 for s in plan.steps)
    assert len(server.requests) == 1
    req = server.requests[0]
    assert req["path"] == "/v1/chat/completions"
    assert req["headers"]["Authorization"] == "Bearer sk-test"
    body = req["body"]
    assert body["model"] == "test-model" and body["temperature"] == 0
    assert body["response_format"] == {"type": "json_object"}
    system, user = body["messages"]
    assert system["role"] == "system" and "JSON only" in system["content"]
    assert "turn left" in system["content"] and "salsa dance" in system["content"]
    assert user == {"role": "user", "content": "walk forward, then squat, then wave twice"}


def test_llm_env_defaults_and_no_key(server, vocab, monkeypatch):
    for var in ("SKILLMOTION_LLM_API_KEY", "OPENAI_API_KEY", "SKILLMOTION_LLM_BASE_URL"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("OPENAI_BASE_URL", server.url)
    monkeypatch.setenv("SKILLMOTION_LLM_MODEL", "env-model")
    server.reply("```json\n" + _steps(("kick", "kick")) + "\n```")  # a fence some servers add
    plan = make_planner("llm").plan("kick", vocab)
    assert plan.labels == ["kick"]
    assert server.requests[0]["body"]["model"] == "env-model"
    assert "Authorization" not in server.requests[0]["headers"]


@pytest.mark.parametrize("bad, error_text", [
    (_steps(("backflip", "do a backflip")), "'backflip' is not a label of the vocabulary"),
    ("Sure! Here is your plan: kick", "not valid JSON"),
    (json.dumps({"steps": []}), "should be non-empty"),
    (json.dumps({"steps": [{"label": "kick", "phrase": "kick"}], "why": "because"}), "Additional properties"),
], ids=["unknown-label", "not-json", "no-steps", "extra-property"])
def test_llm_invalid_then_valid(server, vocab, bad, error_text):
    server.reply(bad)
    server.reply(_steps(("kick", "kick")))
    plan = LlmPlanner(base_url=server.url, model="m", timeout_s=5).plan("kick", vocab)
    assert plan.labels == ["kick"]
    assert len(server.requests) == 2
    retry = server.requests[1]["body"]["messages"]
    assert len(retry) == 4
    assert retry[2] == {"role": "assistant", "content": bad}
    assert retry[3]["role"] == "user" and error_text in retry[3]["content"]
    assert plan.warnings and error_text in plan.warnings[0]


def test_llm_invalid_twice(server, vocab):
    server.reply(_steps(("backflip", "backflip")))
    server.reply(_steps(("moonwalk", "moonwalk")))
    server.reply(_steps(("kick", "kick")))  # must never be asked for: exactly one retry
    with pytest.raises(PlanningError, match="invalid plan twice") as info:
        LlmPlanner(base_url=server.url, model="m", timeout_s=5).plan("backflip", vocab)
    assert "moonwalk" in info.value.message and info.value.code == "SKM801"
    assert len(server.requests) == 2


def test_llm_http_error(server, vocab):
    server.replies.append((500, '{"error": "model exploded"}'))
    with pytest.raises(PlanningError, match="HTTP 500") as info:
        LlmPlanner(base_url=server.url, model="m", timeout_s=5).plan("kick", vocab)
    assert "model exploded" in info.value.message
    assert len(server.requests) == 1  # no retry and no offline fallback on a transport error


def test_llm_unreachable(vocab, monkeypatch):
    monkeypatch.setenv("NO_PROXY", "127.0.0.1")
    with socket.socket() as sock:  # a port that was free a moment ago: nothing listens there
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with pytest.raises(PlanningError, match="cannot reach"):
        LlmPlanner(base_url=f"http://127.0.0.1:{port}/v1", model="m", timeout_s=2).plan("kick", vocab)


def test_llm_not_a_chat_completion(server, vocab):
    server.replies.append((200, '{"hello": "world"}'))
    with pytest.raises(PlanningError, match="did not return a chat completion"):
        LlmPlanner(base_url=server.url, model="m", timeout_s=5).plan("kick", vocab)


def test_llm_missing_configuration(monkeypatch):
    for var in ("SKILLMOTION_LLM_BASE_URL", "OPENAI_BASE_URL", "SKILLMOTION_LLM_MODEL"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(PlanningError) as info:
        LlmPlanner()
    assert "SKILLMOTION_LLM_BASE_URL" in info.value.message and "OPENAI_BASE_URL" in info.value.message
    assert "SKILLMOTION_LLM_MODEL" in info.value.message
    with pytest.raises(PlanningError, match="SKILLMOTION_LLM_MODEL") as info:
        LlmPlanner(base_url="http://127.0.0.1:1/v1")
    assert "BASE_URL" not in info.value.message


def test_llm_empty_instruction_asks_nothing(server, vocab):
    with pytest.raises(PlanningError, match="empty instruction"):
        LlmPlanner(base_url=server.url, model="m").plan("  ", vocab)
    assert server.requests == []


def test_plan_schema_and_reply_parser(vocab):
    Draft202012Validator.check_schema(PLAN_SCHEMA)
    steps = parse_plan_reply(_steps(("dance", "salsa")), vocab)
    assert [(s.label, s.phrase, s.match) for s in steps] == [("dance", "salsa", "llm")]
    for bad in ('{"steps": [{"label": "kick"}]}', '{"steps": [{"label": 3, "phrase": "x"}]}', "[]", None,
                _steps(("salsa", "salsa"))):  # an alias is not a label
        with pytest.raises(PlanningError):
            parse_plan_reply(bad, vocab)
