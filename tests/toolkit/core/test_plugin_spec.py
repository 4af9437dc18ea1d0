"""PluginSpec, a plug-in and its parameters as one value: read from the command line and from a
record alike, written as it is read, checked once, built from what was checked."""

from __future__ import annotations

import pytest

import toolkit.core.registry as registry_module
from toolkit.core.errors import ToolkitError
from toolkit.core.plugin_spec import PluginSpec
from toolkit.run import RunSpec


def test_a_record_reads_back_as_the_value_that_wrote_it():
    spec = PluginSpec.from_command_line("enhancer", "lime", [("gamma", 0.7)], {"strategy": 2})
    record = spec.record()
    assert record == {"enhancer": "lime", "enhancer_params": {"strategy": 2, "gamma": 0.7}}
    assert PluginSpec.from_record("enhancer", record) == spec
    assert PluginSpec.from_record("tracker", {"tracker": "kcf", "tracker_params": None}) == PluginSpec("tracker", "kcf")
    with pytest.raises(ToolkitError, match="^enhancer_params is not an object$"):
        PluginSpec.from_record("enhancer", {"enhancer": "lime", "enhancer_params": [1]})


def test_checked_once_with_one_signature_read_and_built_without_a_second_check(monkeypatch):
    reads, checks = [], []
    real_signature, real_check = registry_module.signature_of, registry_module.Registry.check_arguments
    monkeypatch.setattr(registry_module, "signature_of", lambda f: reads.append(f) or real_signature(f))
    monkeypatch.setattr(registry_module.Registry, "check_arguments",
                        lambda self, name, **kw: checks.append(name) or real_check(self, name, **kw))
    spec = PluginSpec.from_command_line("enhancer", "lime", [("gamma", 0.7)], {})
    assert spec.validated() is spec and spec.build().gamma == 0.7
    assert (len(reads), checks) == (1, ["lime"])
    # a value given another parameter is a new value: checked again
    assert spec.with_params(strategy=1).build().strategy == 1 and checks == ["lime", "lime"]
    checks.clear()
    chain = PluginSpec("enhancer", "lime+nlmeans", {"gamma": 0.7, "h": 4}).validated()
    assert [stage.gamma if i == 0 else stage.h for i, stage in enumerate(chain.build().stages)] == [0.7, 4]
    assert checks == ["lime+nlmeans", "lime", "nlmeans"]  # each stage's share with the chain, once


def test_a_tag_arrives_in_the_checked_arguments_and_clashes_stay_one_line():
    spec = PluginSpec("tracker", "nanotrack.opencv", {"threads": 2}).validated()
    assert spec.arguments == {"preset": "opencv", "threads": 2} and spec.params == {"threads": 2}
    with pytest.raises(ToolkitError, match="^tracker nanotrack.opencv already sets preset"):
        PluginSpec.from_command_line("tracker", "nanotrack.opencv", [("preset", "authors")], {})
    with pytest.raises(ToolkitError, match=r"^enhancer lime has no parameter 'gama' \(it takes: .*gamma"):
        PluginSpec("enhancer", "lime", {"gama": 1.0}).validated()


def test_a_run_spec_takes_names_or_values_of_its_own_kind():
    spec = RunSpec("csrt", "lime")
    assert spec.tracker == PluginSpec("tracker", "csrt") and spec.enhancer == PluginSpec("enhancer", "lime")
    assert spec.run_name == "csrt_lime" and RunSpec("kcf").enhancer.name == "identity"
    assert hash(PluginSpec("enhancer", "lime", {"gamma": 1})) == hash(PluginSpec("enhancer", "lime", {"gamma": 1}))
    with pytest.raises(ValueError, match="RunSpec.tracker must be a tracker, not the enhancer lime"):
        RunSpec(PluginSpec("enhancer", "lime"))
