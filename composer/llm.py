"""The LLM planner: any OpenAI-compatible chat-completions endpoint turns an instruction into a plan.

It exists for instructions the offline rules cannot read (free paraphrase). The model sees only the
library's labels and aliases and must reply with JSON of :data:`skillmotion_composer.plan.PLAN_SCHEMA`; the reply
is validated against that schema and the vocabulary (:func:`parse_plan_reply`), an invalid reply gets
exactly one retry that shows the model its error, and then the planner fails with a
:class:`skillmotion_composer.errors.PlanningError`. It never falls back to the offline planner: a plan the user did
not ask for is worse than a clear error. The HTTP client (:class:`ChatClient`) uses only the standard
library, and every transport failure becomes a ``PlanningError`` naming the endpoint.
"""

from __future__ import annotations

import json
import os
import re
import urllib.error
import urllib.request
from typing import Any

from jsonschema import Draft202012Validator

from skillmotion_composer.errors import PlanningError
from skillmotion_composer.plan import PLAN_SCHEMA, Plan, PlanStep
from skillmotion_composer.vocabulary import Vocabulary, nearest_labels, require_vocabulary

__all__ = ["ChatClient", "LlmPlanner", "parse_plan_reply"]

_PLAN_VALIDATOR = Draft202012Validator(PLAN_SCHEMA)
_REPLY_FORM = '{"steps": [{"label": "<one of the labels>", "phrase": "<the words of the instruction>"}]}'


def _strip_fence(content: str) -> str:
    """Drop one Markdown code fence around the JSON: some servers add it despite ``response_format``."""
    m = re.fullmatch(r"\s*```(?:json)?\s*(.*?)\s*```\s*", content, re.DOTALL | re.IGNORECASE)
    return m.group(1) if m else content


def parse_plan_reply(content: Any, vocabulary: Vocabulary) -> tuple[PlanStep, ...]:
    """Validate an LLM reply (JSON text) against :data:`PLAN_SCHEMA` and the vocabulary.

    Raises :class:`PlanningError` whose message is the validation error, worded for the model to read
    on the retry as much as for a user.
    """
    if not isinstance(content, str):
        raise PlanningError(f"reply has no text content (got {type(content).__name__})")
    try:
        doc = json.loads(_strip_fence(content))
    except json.JSONDecodeError as exc:
        raise PlanningError(f"reply is not valid JSON: {exc}") from None
    errors = sorted(_PLAN_VALIDATOR.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if errors:
        msgs = []
        for e in errors[:5]:
            where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in e.absolute_path)
            msgs.append(f"{'reply' + where}: {e.message}")
        raise PlanningError("reply does not match the plan schema: " + "; ".join(msgs))
    unknown = [(i, s["label"]) for i, s in enumerate(doc["steps"]) if s["label"] not in vocabulary.labels]
    if unknown:
        msgs = []
        for i, label in unknown:
            near = nearest_labels(label, vocabulary)
            msgs.append(f"steps[{i}].label {label!r} is not a label of the vocabulary (nearest: {', '.join(near)})")
        raise PlanningError("; ".join(msgs), phrase=unknown[0][1],
                            suggestions=nearest_labels(unknown[0][1], vocabulary))
    return tuple(PlanStep(label=s["label"], phrase=s["phrase"], match="llm", score=1.0) for s in doc["steps"])


def _system_prompt(vocabulary: Vocabulary) -> str:
    by_label: dict[str, list[str]] = {}
    for alias, label in sorted(vocabulary.aliases.items()):
        by_label.setdefault(label, []).append(alias)
    lines = []
    for label in sorted(vocabulary.labels):
        aliases = by_label.get(label)
        lines.append(f"- {label}" + (f" (also called: {', '.join(aliases)})" if aliases else ""))
    return (
        "You plan motion sequences for a humanoid robot. Turn the user's instruction into the ordered "
        "list of skills to perform, choosing every label ONLY from the list below (write the label, "
        "not an alias). Repeat a step once per repetition: 'wave twice' is two 'wave' steps. Do not "
        "describe trajectories.\n\n"
        "Available labels:\n" + "\n".join(lines) + "\n\n"
        "Reply with JSON only, no prose and no code fence, exactly of this form:\n" + _REPLY_FORM
    )


class ChatClient:
    """A minimal client for ``POST {base_url}/chat/completions`` that returns the first choice's text.

    Requests ask for temperature 0 and a JSON object reply. HTTP errors, unreachable endpoints,
    timeouts and replies that are not a chat completion all raise :class:`PlanningError`.
    """

    def __init__(self, base_url: str, model: str, api_key: str | None = None, timeout_s: float = 30.0) -> None:
        self.base_url = base_url.rstrip("/")
        self.model = model
        self.api_key = api_key
        self.timeout_s = timeout_s

    @property
    def url(self) -> str:
        return f"{self.base_url}/chat/completions"

    def complete(self, messages: list[dict[str, str]]) -> Any:
        """The ``content`` of the first choice's message (``None`` or a non-string if the server sent one)."""
        body = json.dumps({"model": self.model, "messages": messages, "temperature": 0,
                           "response_format": {"type": "json_object"}}).encode("utf-8")
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        request = urllib.request.Request(self.url, data=body, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(request, timeout=self.timeout_s) as response:
                raw = response.read()
        except urllib.error.HTTPError as exc:
            try:
                detail = exc.read(500).decode("utf-8", "replace").strip()
            except Exception:  # the body is only a courtesy: the status is the error
                detail = ""
            raise PlanningError(f"LLM endpoint {self.url} answered HTTP {exc.code} {exc.reason}"
                                + (f": {detail}" if detail else "")) from None
        except urllib.error.URLError as exc:
            raise PlanningError(f"cannot reach LLM endpoint {self.url}: {exc.reason}") from None
        except (TimeoutError, OSError) as exc:
            raise PlanningError(f"LLM endpoint {self.url} failed: {exc}") from None
        try:
            return json.loads(raw)["choices"][0]["message"].get("content")
        except (ValueError, KeyError, IndexError, TypeError, AttributeError):
            raise PlanningError(f"LLM endpoint {self.url} did not return a chat completion: "
                                f"{raw[:300].decode('utf-8', 'replace')!r}") from None


class LlmPlanner:
    """A planner backed by any OpenAI-compatible chat-completions endpoint (OpenAI, vLLM, Ollama...).

    The reply must validate against :data:`PLAN_SCHEMA` and name only vocabulary labels; an invalid
    reply gets exactly one retry that shows the model its error, then fails. It never falls back to the
    offline planner: a plan the user did not ask for is worse than a clear error.

    Unset arguments come from the environment: ``$SKILLMOTION_LLM_BASE_URL`` (else
    ``$OPENAI_BASE_URL``), ``$SKILLMOTION_LLM_MODEL`` and ``$SKILLMOTION_LLM_API_KEY`` (else
    ``$OPENAI_API_KEY``; no key sends no ``Authorization`` header).
    """

    name = "llm"

    def __init__(self, base_url: str | None = None, model: str | None = None, api_key: str | None = None,
                 timeout_s: float = 30.0) -> None:
        base_url = base_url or os.environ.get("SKILLMOTION_LLM_BASE_URL") or os.environ.get("OPENAI_BASE_URL")
        model = model or os.environ.get("SKILLMOTION_LLM_MODEL")
        missing = []
        if not base_url:
            missing.append("an endpoint: base_url, or $SKILLMOTION_LLM_BASE_URL / $OPENAI_BASE_URL "
                           "(e.g. http://localhost:8000/v1)")
        if not model:
            missing.append("a model name: model, or $SKILLMOTION_LLM_MODEL")
        if missing or not base_url or not model:
            raise PlanningError("the LLM planner needs " + " and ".join(missing))
        self.base_url = base_url.rstrip("/")
        self.model = model
        self.api_key = api_key or os.environ.get("SKILLMOTION_LLM_API_KEY") or os.environ.get("OPENAI_API_KEY")
        self.timeout_s = timeout_s

    @property
    def url(self) -> str:
        return f"{self.base_url}/chat/completions"

    def _complete(self, messages: list[dict[str, str]]) -> Any:
        """One request with the planner's current settings (they stay plain, assignable attributes)."""
        return ChatClient(self.base_url, self.model, self.api_key, self.timeout_s).complete(messages)

    def plan(self, instruction: str, vocabulary: Vocabulary) -> Plan:
        require_vocabulary(vocabulary)
        if not (instruction or "").strip():
            raise PlanningError("empty instruction", phrase=instruction)
        messages = [{"role": "system", "content": _system_prompt(vocabulary)},
                    {"role": "user", "content": instruction}]
        content = self._complete(messages)
        try:
            steps = parse_plan_reply(content, vocabulary)
            warnings: tuple[str, ...] = ()
        except PlanningError as first:
            messages += [
                {"role": "assistant", "content": content if isinstance(content, str) else json.dumps(content)},
                {"role": "user", "content": f"Your reply was invalid: {first.message}\n"
                                            f"Reply again with JSON only, exactly of the form {_REPLY_FORM}, "
                                            "using only the available labels."},
            ]
            content = self._complete(messages)
            try:
                steps = parse_plan_reply(content, vocabulary)
            except PlanningError as second:
                raise PlanningError(f"the LLM planner gave an invalid plan twice: {second.message} "
                                    f"(first reply: {first.message})", phrase=instruction,
                                    suggestions=second.suggestions) from None
            warnings = (f"first LLM reply was invalid and was retried: {first.message}",)
        return Plan(instruction=instruction, steps=steps, planner=self.name, warnings=warnings)
