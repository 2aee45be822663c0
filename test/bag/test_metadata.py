"""bag/metadata.py: the metadata.yaml of a closed bag is rosbag2's version 9, field for field."""

from __future__ import annotations

import pytest
import yaml
from support.bags import RELIABLE, TOPICS, V9_KEYS, all_types_bag

from input_design_ros.bag import type_hash


@pytest.fixture(scope="module")
def full_bag(tmp_path_factory):
    return all_types_bag(tmp_path_factory.mktemp("bags"))


def test_metadata_yaml_is_version_9(full_bag):
    path, rows = full_bag
    meta = yaml.safe_load((path / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert list(meta) == ["rosbag2_bagfile_information"] and list(info) == V9_KEYS
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    first, last = rows[0][4], rows[-1][4]
    assert info["starting_time"] == {"nanoseconds_since_epoch": first}
    assert info["duration"] == {"nanoseconds": last - first}
    assert info["message_count"] == len(rows)
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["all_types_0.mcap"]
    assert info["files"] == [{"path": "all_types_0.mcap", "starting_time": {"nanoseconds_since_epoch": first},
                              "duration": {"nanoseconds": last - first}, "message_count": len(rows)}]
    assert info["custom_data"] == {"experiment": "f16", "epoch": "3"}
    for entry, (topic, type_name) in zip(info["topics_with_message_count"], TOPICS.items()):
        assert list(entry) == ["topic_metadata", "message_count"] and entry["message_count"] == 3
        assert entry["topic_metadata"] == {
            "name": topic, "type": type_name, "serialization_format": "cdr",
            "offered_qos_profiles": [RELIABLE], "type_description_hash": type_hash(type_name)}
        assert list(entry["topic_metadata"]["offered_qos_profiles"][0]) == list(RELIABLE)
