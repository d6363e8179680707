"""Component metadata as PX4 serves it: COMPONENT_METADATA -> general JSON -> parameters.json.xz, over FTP.

In process: the files are shaped as the MAVLink schemas (general.schema.json,
parameter.schema.json) say, hold every parameter with the table's type,
unit, range and default, and carry CRCs computed the way PX4's
generate_crc.py does; the messages have the spec's CRC extras (computed by
pymavlink's own generator from the spec's field list); a client following
the URIs through the vehicle's FTP gets the files.  End to end: MAVSDK's
own component_metadata plugin fetches our parameter metadata from a running
``quad-autopilot``.
"""

from __future__ import annotations

import json
import lzma
import re
import struct
import time

import numpy as np
import pytest

from autopilot.mavlink import component_metadata as C
from autopilot.mavlink import ftp
from autopilot.parameters import SPECS
from autopilot.wire._dialect import mavlink as M
from autopilot.wire.param_meta import PARAM_META
from tests.autopilot.mavlink.test_ftp import data_of, error_of, header, reference_crc32, request

META = C.ComponentMetadata.from_specs(SPECS)
TYPES = {"Uint8", "Int8", "Uint16", "Int16", "Uint32", "Int32", "Float"}
# the properties parameter.schema.json allows for a parameter, and its name pattern
PARAM_KEYS = {"name", "type", "shortDesc", "longDesc", "units", "default", "decimalPlaces", "min", "max",
              "increment", "rebootRequired", "group", "category", "volatile", "values", "bitmask", "readOnly"}  # fmt: skip
NAME_RE = re.compile(r"^[\.\-a-zA-Z0-9_\{\}]{1,16}$")


def general() -> dict:
    return json.loads(META.files[C.GENERAL_PATH])


def parameters() -> dict:
    return json.loads(lzma.decompress(META.files[C.PARAMETER_PATH]))


def test_the_general_file_is_schema_shaped_and_names_the_parameter_file_with_its_crc():
    doc = general()
    assert set(doc) == {"version", "metadataTypes"} and isinstance(doc["version"], int) and doc["version"] >= 1
    (entry,) = doc["metadataTypes"]
    assert set(entry) <= {"type", "uri", "fileCrc", "uriFallback", "fileCrcFallback", "translationUri",
                          "translationUriFallback"}  # fmt: skip
    assert entry["type"] == C.COMP_METADATA_TYPE_PARAMETER == 1
    assert entry["uri"] == "mftp://etc/extras/parameters.json.xz"
    assert entry["fileCrc"] == reference_crc32(META.files[C.PARAMETER_PATH])  # over the file as served (PX4's)
    assert META.general_crc == reference_crc32(META.files[C.GENERAL_PATH])


def test_every_parameter_is_described_with_the_tables_type_unit_range_and_default():
    doc = parameters()
    assert set(doc) == {"version", "parameters"} and doc["version"] >= 3  # parameter.schema.json's minimum
    entries = doc["parameters"]
    assert [e["name"] for e in entries] == [s.name for s in SPECS] == list(PARAM_META)
    for entry, spec in zip(entries, SPECS, strict=True):
        assert set(entry) <= PARAM_KEYS and NAME_RE.match(entry["name"]) and entry["type"] in TYPES
        assert entry["type"] == {M.MAV_PARAM_TYPE_REAL32: "Float", M.MAV_PARAM_TYPE_INT32: "Int32"}[spec.param_type]
        assert entry["shortDesc"] == PARAM_META[spec.name].description
        assert entry.get("units", "") == PARAM_META[spec.name].unit
        as_wire = np.float32 if spec.param_type == M.MAV_PARAM_TYPE_REAL32 else int  # what PARAM_VALUE carries
        assert [as_wire(entry[k]) for k in ("min", "max", "default")] == [spec.min, spec.max, spec.default]
        assert isinstance(entry["group"], str) and entry["group"]
    cruise = next(e for e in entries if e["name"] == "MPC_XY_CRUISE")
    assert (cruise["units"], cruise["min"], cruise["max"]) == ("m/s", 0.1, 15.0)  # the shortest float32 decimals


def test_mavlink_crc32_is_px4s_and_what_mavproxy_checks_against():
    assert C.mavlink_crc32(b"123456789") == reference_crc32(b"123456789") == 0x2DFD2D88
    assert C.mavlink_crc32(b"56789", C.mavlink_crc32(b"1234")) == 0x2DFD2D88  # continues, as CalcFileCRC32 reads


SPEC_XML = """<?xml version="1.0"?><mavlink><version>3</version><messages>
<message id="395" name="COMPONENT_INFORMATION"><description>d</description>
 <field type="uint32_t" name="time_boot_ms">t</field><field type="uint32_t" name="general_metadata_file_crc">c</field>
 <field type="char[100]" name="general_metadata_uri">u</field>
 <field type="uint32_t" name="peripherals_metadata_file_crc">c</field>
 <field type="char[100]" name="peripherals_metadata_uri">u</field></message>
<message id="397" name="COMPONENT_METADATA"><description>d</description>
 <field type="uint32_t" name="time_boot_ms">t</field><field type="uint32_t" name="file_crc">c</field>
 <field type="char[100]" name="uri">u</field></message>
</messages></mavlink>"""


def test_the_messages_have_the_specs_crc_extra_and_decode_with_pymavlink(tmp_path):
    from pymavlink.generator import mavparse

    (tmp_path / "spec.xml").write_text(SPEC_XML)
    spec = {m.id: m for m in mavparse.MAVXML(str(tmp_path / "spec.xml"), wire_protocol_version="2.0").message}
    for cls in (C.ComponentMetadataMessage, C.ComponentInformationMessage):
        assert cls.crc_extra == spec[cls.id].crc_extra, cls.msgname
        assert cls.unpacker.size == spec[cls.id].wire_length
    assert C.ComponentMetadataMessage.crc_extra == 182  # MAVLINK_MSG_ID_COMPONENT_METADATA_CRC of the C headers


def test_request_message_is_answered_by_an_ack_then_component_metadata(vehicle):
    from tests.autopilot.test_vehicle_protocol import Ground

    ground = Ground(vehicle)
    for msg_id, name in ((397, "COMPONENT_METADATA"), (395, "COMPONENT_INFORMATION")):
        out = ground.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, 0, 0, 0, 0, 0, 0))
        kinds = [m.get_type() for m in out if m.get_type() in ("COMMAND_ACK", name)]
        assert kinds == ["COMMAND_ACK", name], kinds
        ack, msg = [m for m in out if m.get_type() in ("COMMAND_ACK", name)]
        assert ack.result == M.MAV_RESULT_ACCEPTED
        uri, crc = ((msg.uri, msg.file_crc) if msg_id == 397 else
                    (msg.general_metadata_uri, msg.general_metadata_file_crc))  # fmt: skip
        assert (uri, crc) == ("mftp://etc/extras/component_general.json", META.general_crc)


def download(wire, server, path: str, session: int = 0) -> bytes:
    """OpenFileRO, bursts to the end, TerminateSession: what MAVSDK's download_async does."""
    (opened,) = wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, path.encode() + b"\0", seq=1,
                                                     session=session))  # fmt: skip
    (size,) = struct.unpack("<I", data_of(opened))
    got, seq = b"", 2
    while len(got) < size:
        for reply in wire.exchange(server.handle, request(ftp.OP_BURST_READ_FILE, seq=seq, session=session,
                                                          offset=len(got), size=ftp.MAX_DATA)):  # fmt: skip
            assert header(reply)[2] == ftp.OP_ACK and header(reply)[6] == len(got)
            got += data_of(reply)
        seq += 100
    (done,) = wire.exchange(server.handle, request(ftp.OP_TERMINATE_SESSION, seq=seq, session=session))
    assert header(done)[2] == ftp.OP_ACK
    return got


def test_a_client_following_the_uris_through_the_vehicles_ftp_gets_the_parameter_metadata(wire, vehicle):
    from tests.autopilot.test_vehicle_protocol import Ground

    server = Ground(vehicle).ap.protocol.ftp  # the autopilot's own server
    general_doc = json.loads(download(wire, server, META.general_uri.removeprefix("mftp://")))
    assert general_doc == general()
    (entry,) = general_doc["metadataTypes"]
    blob = download(wire, server, entry["uri"].removeprefix("mftp://"))
    assert reference_crc32(blob) == entry["fileCrc"]
    assert json.loads(lzma.decompress(blob)) == C.parameter_metadata(SPECS)


# ---------------------------------------------------------------------- end to end: MAVSDK's plugin
@pytest.mark.e2e
def test_mavsdks_component_metadata_plugin_gets_our_parameter_metadata(tmp_path, monkeypatch):
    pytest.importorskip("mavsdk", minversion="4.0")
    from mavsdk.plugins.component_metadata import ComponentMetadata, MetadataType

    from tests.autopilot.test_mavsdk import Drone

    # MAVSDK caches by CRC under $HOME/.cache/mavsdk, whatever XDG_CACHE_HOME says: a fresh home makes it fetch
    monkeypatch.setenv("HOME", str(tmp_path))
    drone = Drone(tmp_path / "ap")
    try:
        plugin = ComponentMetadata(drone.system)
        updates = []
        plugin.subscribe_metadata_available(lambda update, _ud: updates.append((update.compid, update.type)))
        plugin.request_autopilot_component()
        deadline = time.monotonic() + 60.0
        while (1, MetadataType.ALL_COMPLETED) not in updates and time.monotonic() < deadline:
            time.sleep(0.1)
        assert (1, MetadataType.PARAMETER) in updates, updates
        doc = json.loads(plugin.get_metadata(1, MetadataType.PARAMETER).json_metadata)
        assert doc == C.parameter_metadata(SPECS)
        assert list((tmp_path / ".cache" / "mavsdk").rglob("*.cache")), "MAVSDK cached nothing: did it download?"
    finally:
        drone.close()


def test_the_files_are_made_once_per_set_of_specs_and_anew_for_other_specs():
    import dataclasses

    again = C.ComponentMetadata.from_specs(list(SPECS))  # another vehicle's build with the same parameters
    assert again.files[C.PARAMETER_PATH] is META.files[C.PARAMETER_PATH]  # not compressed a second time
    assert again.files == META.files and again.general_crc == META.general_crc
    assert again.files is not META.files  # each vehicle's FTP tree has its own mapping
    other = (dataclasses.replace(SPECS[0], description="another description"),) + tuple(SPECS[1:])
    changed = C.ComponentMetadata.from_specs(other)
    assert "another description" in lzma.decompress(changed.files[C.PARAMETER_PATH]).decode()
    assert changed.general_crc != META.general_crc
