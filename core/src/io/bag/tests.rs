use std::io::Write;

use super::*;

/// A header of `name=value` fields.
fn header(fields: &[(&str, &[u8])]) -> Vec<u8> {
    let mut h = Vec::new();
    for (k, v) in fields {
        h.extend(((k.len() + 1 + v.len()) as u32).to_le_bytes());
        h.extend(k.as_bytes());
        h.push(b'=');
        h.extend(*v);
    }
    h
}

fn record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
    let h = header(fields);
    let mut r = (h.len() as u32).to_le_bytes().to_vec();
    r.extend(h);
    r.extend((data.len() as u32).to_le_bytes());
    r.extend(data);
    r
}

fn connection(conn: u32, topic: &str) -> Vec<u8> {
    let data = header(&[
        ("topic", topic.as_bytes()),
        ("type", b"std_msgs/String"),
        ("md5sum", b"992ce8a1687cec8c8bd883ec73ca41d1"),
        ("message_definition", b"string data\n"),
    ]);
    record(&[("op", &[OP_CONNECTION]), ("conn", &conn.to_le_bytes()), ("topic", topic.as_bytes())], &data)
}

fn message(conn: u32, secs: u32, nsecs: u32, payload: &[u8]) -> Vec<u8> {
    let mut time = secs.to_le_bytes().to_vec();
    time.extend(nsecs.to_le_bytes());
    record(&[("op", &[OP_MESSAGE]), ("conn", &conn.to_le_bytes()), ("time", &time)], payload)
}

/// A bag of one chunk in `compression`, two connections and three messages, then an index record
/// and the connections repeated (as rosbag writes them).
fn bag(compression: &str) -> Vec<u8> {
    let mut inner = connection(0, "/a");
    inner.extend(message(0, 1, 5, b"\x01\x00\x00\x00x"));
    inner.extend(connection(7, "/b"));
    inner.extend(message(7, 2, 0, b"\x02\x00\x00\x00yz"));
    inner.extend(message(0, 3, 1, b"\x00\x00\x00\x00"));
    let packed = match compression {
        "none" => inner.clone(),
        "bz2" => {
            let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
            e.write_all(&inner).expect("bz2");
            e.finish().expect("bz2")
        }
        "lz4" => {
            let mut e = lz4::EncoderBuilder::new().build(Vec::new()).expect("lz4");
            e.write_all(&inner).expect("lz4");
            let (out, r) = e.finish();
            r.expect("lz4");
            out
        }
        _ => unreachable!(),
    };
    let mut b = MAGIC.to_vec();
    let mut bag_header = record(
        &[("op", &[OP_BAG_HEADER]), ("index_pos", &0u64.to_le_bytes()), ("conn_count", &2u32.to_le_bytes())],
        &[b' '; 32],
    );
    b.append(&mut bag_header);
    b.extend(record(
        &[("op", &[OP_CHUNK]), ("compression", compression.as_bytes()), ("size", &(inner.len() as u32).to_le_bytes())],
        &packed,
    ));
    b.extend(record(&[("op", &[0x04]), ("ver", &1u32.to_le_bytes()), ("conn", &0u32.to_le_bytes())], &[0; 12]));
    b.extend(connection(0, "/a"));
    b.extend(connection(7, "/b"));
    b
}

/// Topic, log time, payload and channel id of each message.
type Messages = Vec<(String, u64, Vec<u8>, u16)>;

fn read(bytes: &[u8], limit: usize) -> Result<Messages> {
    let mut out = Vec::new();
    stream_bag_messages(bytes, limit, |m| {
        assert_eq!((m.channel.message_encoding.as_str(), m.channel.schema_encoding.as_str()), ("ros1", "ros1msg"));
        assert_eq!(m.channel.schema_name, "std_msgs/String");
        assert_eq!(m.channel.schema_data, b"string data\n");
        out.push((m.channel.topic.clone(), m.log_time, m.data.to_vec(), m.channel.id));
        Ok(Flow::Go)
    })?;
    Ok(out)
}

#[test]
fn chunks_of_every_compression_give_the_same_messages() {
    let want = vec![
        ("/a".to_string(), 1_000_000_005, b"\x01\x00\x00\x00x".to_vec(), 1),
        ("/b".to_string(), 2_000_000_000, b"\x02\x00\x00\x00yz".to_vec(), 2),
        ("/a".to_string(), 3_000_000_001, b"\x00\x00\x00\x00".to_vec(), 1),
    ];
    for c in ["none", "bz2", "lz4"] {
        assert_eq!(read(&bag(c), 1 << 20).expect(c), want, "{c}");
    }
}

#[test]
fn damaged_bags_are_errors_that_say_where() {
    let good = bag("bz2");
    // Cut anywhere inside a record: an error, never a panic or a silent short read.
    let chunk_end = good.len()
        - connection(0, "/a").len() * 2
        - 12
        - 8
        - header(&[("op", &[4]), ("ver", &[0; 4]), ("conn", &[0; 4])]).len();
    for cut in [MAGIC.len() + 2, MAGIC.len() + 30, chunk_end - 3] {
        let e = read(&good[..cut], 1 << 20).expect_err("cut").to_string();
        assert!(e.contains("ROS 1 bag") && e.contains("ends inside"), "cut at {cut}: {e}");
    }
    // A chunk that declares more than the limit is refused before it is inflated.
    let e = read(&bag("none"), 64).expect_err("limit").to_string();
    assert!(e.contains("more than the 64-byte limit"), "{e}");
    // A message on a connection never declared.
    let mut orphan = MAGIC.to_vec();
    orphan.extend(message(3, 0, 0, b""));
    let e = read(&orphan, 1 << 20).expect_err("orphan").to_string();
    assert!(e.contains("connection 3"), "{e}");
    // An unknown compression is named.
    let mut odd = MAGIC.to_vec();
    odd.extend(record(&[("op", &[OP_CHUNK]), ("compression", b"zstd"), ("size", &4u32.to_le_bytes())], &[0; 4]));
    let e = read(&odd, 1 << 20).expect_err("zstd").to_string();
    assert!(e.contains("\"zstd\""), "{e}");
    // A header field without '=' or with a lying length.
    let mut broken = MAGIC.to_vec();
    broken.extend(8u32.to_le_bytes());
    broken.extend(200u32.to_le_bytes());
    broken.extend(b"op=\x02");
    broken.extend(0u32.to_le_bytes());
    let e = read(&broken, 1 << 20).expect_err("field").to_string();
    assert!(e.contains("runs past"), "{e}");
    // Garbage after the magic's first bytes: not a bag.
    let e = read(b"#ROSBAG V1.2\nxxxx", 1 << 20).expect_err("v1.2").to_string();
    assert!(e.contains("not \"#ROSBAG V2.0"), "{e}");
}
