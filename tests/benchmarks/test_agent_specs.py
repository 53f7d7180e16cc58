"""benchmarks.agent_specs: agent specs of the command lines."""

import pytest

from benchmarks.agent_specs import parse_agent_spec


def test_a_spec_splits_into_a_name_and_arguments():
    assert parse_agent_spec("pyramid:layers=2,window=3") == ("pyramid", {"layers": 2,
                                                                         "window": 3})
    assert parse_agent_spec("my_pkg.agents:MyAgent:alpha=0.5") == ("my_pkg.agents:MyAgent",
                                                                   {"alpha": 0.5})


@pytest.mark.parametrize("spec", ["pyramid-3:evaluator=cnn,evaluator=small",
                                  "global:alpha=0.5:alpha=0.25"])
def test_an_argument_given_twice_is_refused(spec):
    with pytest.raises(ValueError, match="is given twice"):
        parse_agent_spec(spec)
