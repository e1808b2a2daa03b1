"""The public import path of the bag reader, `railgrip_core.bag.read_bag` (README): the reader lives in
`railgrip_core.bagio.bag`; this module only hands its public names on."""

from .bagio.bag import (BagRecoveryWarning, BagRun, JointStates, MAGIC, RawMessage, TopicSeries, bag_topics,
                        is_railgrip_topic, iter_messages, read_bag, recover_bag)  # noqa: F401

__all__ = ["BagRecoveryWarning", "BagRun", "JointStates", "MAGIC", "RawMessage", "TopicSeries", "bag_topics",
           "is_railgrip_topic", "iter_messages", "read_bag", "recover_bag"]
