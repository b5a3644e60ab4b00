"""Recovery, predictor and look-ahead settings read from JSON-like documents (skillmotion_runner.config_fields): an
unknown field or an unreadable value is an error that names the field."""

from __future__ import annotations

import pytest

from skillmotion_runner.recovery.config import LookaheadConfig, PredictorConfig, RecoveryConfig


def test_config_documents_name_the_field_they_cannot_read():
    with pytest.raises(ValueError, match="recovery config: field 'settle_s' is 'slow', not a number"):
        RecoveryConfig.from_dict({"settle_s": "slow"})
    with pytest.raises(ValueError, match="fall predictor config: field 'persist_steps' is 'x', not a whole number"):
        PredictorConfig.from_dict({"persist_steps": "x"})
    with pytest.raises(ValueError, match="look-ahead config: field 'every_s' is None, not a number"):
        LookaheadConfig.from_dict({"every_s": None})
    assert RecoveryConfig.from_dict({"settle_s": "0.6"}).settle_s == 0.6
    with pytest.raises(ValueError, match="recovery config: unknown field 'settle'"):
        RecoveryConfig.from_dict({"settle": 1})


def test_the_recovery_policy_record_is_its_fields_read_strictly():
    """RecoveryPolicy through the record codec: the keys in field order, each setting's own record, a
    JSON round trip to the same bytes; a missing key is its default, the hand-back bound is read with
    float(), an unknown key is refused by name."""
    import json

    from skillmotion_runner.recovery.config import ConfirmRule, RecoveryPolicy

    policy = RecoveryPolicy(recovery=RecoveryConfig(controller="auto"), confirm=ConfirmRule(),
                            handback_max_error_rad=0.3, lookahead=LookaheadConfig(horizon_s=1.0))
    doc = policy.to_dict()
    assert list(doc) == ["predictor", "recovery", "confirm", "handback_max_error_rad", "lookahead"]
    assert doc["confirm"] == {"by_condition": True, "hold_s": "inf"} and doc["recovery"]["controller"] == "auto"
    text = json.dumps(doc)
    assert json.dumps(RecoveryPolicy.from_dict(json.loads(text)).to_dict()) == text
    assert RecoveryPolicy.from_dict({}) == RecoveryPolicy()
    assert RecoveryPolicy.from_dict({"handback_max_error_rad": "0.3"}).handback_max_error_rad == 0.3
    with pytest.raises(ValueError, match="recovery policy: unknown field 'handback'"):
        RecoveryPolicy.from_dict({"handback": 0.3})
    with pytest.raises(ValueError, match="recovery config: unknown field 'settle'"):
        RecoveryPolicy.from_dict({"recovery": {"settle": 1}})
