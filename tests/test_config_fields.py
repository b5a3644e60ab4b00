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
