//! rmw_zenoh's wire, as its Jazzy release (0.2.10) writes it and its design document
//! (`docs/design.md`) describes it: the key expression of a topic, the liveliness tokens that
//! make a node and its publishers visible to `ros2 node list` / `ros2 topic list`, an entity's
//! GID, QoS in the tokens' compact form, and the attachment of every sample.

use xxhash_rust::xxh3::xxh3_128;
use zenoh::bytes::ZBytes;

use crate::interface::Interface;

/// The prefix of every liveliness token (a hermetic namespace: `*` and `**` do not match it).
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// The ROS 2 distribution whose rmw_zenoh the wire follows: they differ in the type hash only.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distro {
    /// Jazzy and later (Kilted, Rolling): REP-2016's RIHS01 hashes.
    #[default]
    Jazzy,
    /// Humble, which has no type hashes: its rmw_zenoh (0.1.x) writes `TypeHashNotSupported`.
    Humble,
}

impl Distro {
    /// The type hash of `interface` in keys and tokens.
    pub fn type_hash(self, interface: &Interface) -> String {
        match self {
            Distro::Jazzy => interface.rihs01(),
            Distro::Humble => "TypeHashNotSupported".to_owned(),
        }
    }
}

/// The key expression of `topic` (a fully qualified ROS name, `/joint_states`) of type
/// `interface` in `domain`: `<domain>/<name without its leading and trailing />/<DDS type
/// name>/<type hash>`.
pub fn topic_key(domain: u32, topic: &str, interface: &Interface, distro: Distro) -> String {
    format!(
        "{domain}/{}/{}/{}",
        topic.trim_matches('/'),
        interface.dds_name(),
        distro.type_hash(interface)
    )
}

/// A ROS name with each `/` replaced by `%` (an empty one is `%`), as tokens carry names: a key
/// expression cannot hold an empty chunk.
pub fn mangle(name: &str) -> String {
    match name.is_empty() {
        true => "%".to_owned(),
        false => name.replace('/', "%"),
    }
}

/// Reliability of a publisher (rmw's `RMW_QOS_POLICY_RELIABILITY_*` values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Every sample delivered.
    Reliable = 1,
    /// Samples may be dropped.
    BestEffort = 2,
}

/// Durability (`RMW_QOS_POLICY_DURABILITY_*`): a transient-local publisher keeps its last
/// samples for subscribers that come later.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// The last samples kept for late subscribers.
    TransientLocal = 1,
    /// Nothing kept.
    Volatile = 2,
}

/// The QoS of a publisher, as far as the role sets it: the history is `KEEP_LAST` of `depth`,
/// deadline, lifespan and liveliness lease are infinite, liveliness automatic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Its reliability.
    pub reliability: Reliability,
    /// Its durability.
    pub durability: Durability,
    /// The history's depth (`KEEP_LAST`).
    pub depth: usize,
}

impl Qos {
    /// `rclcpp::SensorDataQoS`'s shape for streams: best effort, volatile, the newest 5.
    pub const SENSOR_DATA: Qos = Qos {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        depth: 5,
    };
    /// ROS's default profile (`rmw_qos_profile_default`): reliable, volatile, 10 deep.
    pub const DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
    };
    /// What `/robot_description` and `/tf_static` use: reliable, transient local, the last one.
    pub const LATCHED: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::TransientLocal,
        depth: 1,
    };
    /// What `/tf` broadcasters use (tf2's `DynamicBroadcasterQoS`): reliable, 100 deep.
    pub const TF: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 100,
    };

    /// The offer as rosbag2 records it in a channel's `offered_qos_profiles` (its metadata
    /// version 9, Jazzy's: policies by name, durations as `sec` / `nsec`, infinite as rmw's
    /// `RMW_DURATION_INFINITE`): a YAML list of this one profile, which `ros2 bag play`
    /// offers again, so that a transient-local topic stays latched in the replay.
    pub fn rosbag2_offer(&self) -> String {
        const INFINITE: &str = "\n    sec: 9223372036\n    nsec: 854775807";
        let reliability = match self.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best_effort",
        };
        let durability = match self.durability {
            Durability::TransientLocal => "transient_local",
            Durability::Volatile => "volatile",
        };
        format!(
            "- history: keep_last\n  depth: {}\n  reliability: {reliability}\n  durability: \
             {durability}\n  deadline:{INFINITE}\n  lifespan:{INFINITE}\n  liveliness: \
             automatic\n  liveliness_lease_duration:{INFINITE}\n  \
             avoid_ros_namespace_conventions: false\n",
            self.depth
        )
    }

    /// rmw_zenoh's compact form (`qos_to_keyexpr`): each policy left empty where it is
    /// rmw_zenoh's default (reliable, volatile, keep last 42, infinite durations, automatic
    /// liveliness): `reliability:durability:history,depth:deadline s,ns:lifespan
    /// s,ns:liveliness,lease s,ns`.
    pub fn keyexpr(&self) -> String {
        const DEFAULT_DEPTH: usize = 42;
        let reliability = match self.reliability {
            Reliability::Reliable => String::new(),
            other => (other as u8).to_string(),
        };
        let durability = match self.durability {
            Durability::Volatile => String::new(),
            other => (other as u8).to_string(),
        };
        let depth = match self.depth {
            DEFAULT_DEPTH => String::new(),
            other => other.to_string(),
        };
        format!("{reliability}:{durability}:,{depth}:,:,:,,")
    }
}

/// The kinds of a node's entities that the role declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entity {
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
    /// A service server (`SS`): a queryable on the service's key.
    ServiceServer,
}

/// A node of the ROS graph: where its entities' tokens say they live.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The Zenoh session's id, as it prints itself (lowercase hex).
    pub zid: String,
    /// The node's id within the session.
    pub id: u32,
    /// The SROS enclave (`/` for none, as rcl sets it).
    pub enclave: String,
    /// The namespace (`/` for none).
    pub namespace: String,
    /// The node's name.
    pub name: String,
    /// Whose rmw_zenoh the tokens follow.
    pub distro: Distro,
}

impl Node {
    /// The key expression of `topic` of type `interface` ([`topic_key`] in the node's domain).
    pub fn topic_key(&self, topic: &str, interface: &Interface) -> String {
        topic_key(self.domain, topic, interface, self.distro)
    }

    /// `@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<name>`.
    pub fn token(&self) -> String {
        self.entity_prefix(self.id, "NN")
    }

    /// The token of entity `id` (unique within the node), a publisher, a subscription or a
    /// service server of `topic` (or service) with `interface` (a service's type, for a server)
    /// and `qos`: the node's token with the entity's id and kind (`MP`, `MS`, `SS`), then
    /// `<mangled topic>/<DDS type name>/<RIHS01 hash>/<qos>`.
    pub fn entity_token(
        &self,
        id: u32,
        entity: Entity,
        topic: &str,
        interface: &Interface,
        qos: Qos,
    ) -> String {
        let kind = match entity {
            Entity::Publisher => "MP",
            Entity::Subscription => "MS",
            Entity::ServiceServer => "SS",
        };
        format!(
            "{}/{}/{}/{}/{}",
            self.entity_prefix(id, kind),
            mangle(topic),
            interface.dds_name(),
            self.distro.type_hash(interface),
            qos.keyexpr()
        )
    }

    fn entity_prefix(&self, id: u32, kind: &str) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{id}/{kind}/{}/{}/{}",
            self.domain,
            self.zid,
            self.id,
            mangle(&self.enclave),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }
}

/// An entity's GID: XXH3's 128-bit hash of its liveliness token, the low 64 bits first, each
/// half little-endian (rmw_zenoh's `Entity`, on the little-endian hosts it runs on).
pub fn gid(token: &str) -> [u8; 16] {
    let hash = xxh3_128(token.as_bytes());
    let mut gid = [0; 16];
    gid[..8].copy_from_slice(&(hash as u64).to_le_bytes());
    gid[8..].copy_from_slice(&((hash >> 64) as u64).to_le_bytes());
    gid
}

/// Bytes of a sample's attachment.
pub const ATTACHMENT_LEN: usize = 8 + 8 + 1 + 16;

/// The attachment of every sample (rmw_zenoh's `AttachmentData`, through Zenoh's serializer):
/// the publisher's sequence number, the source timestamp in nanoseconds since the Unix epoch,
/// each a little-endian `int64`, then the GID as a sequence: its length (16, one LEB128 byte)
/// and its 16 bytes.
pub fn attachment(sequence: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> ZBytes {
    zenoh_ext::z_serialize(&(sequence, source_timestamp_ns, *gid))
}

/// An attachment's sequence number, source timestamp and GID, or `None` for bytes that are
/// not one (a service request's attachment names the client and its request, and the reply
/// carries them back).
pub fn parse_attachment(bytes: &ZBytes) -> Option<(i64, i64, [u8; 16])> {
    zenoh_ext::z_deserialize(bytes).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interface::STRING;

    // rmw_zenoh's docs/design.md (0.12.0) lists the tokens of demo_nodes_cpp's talker and
    // listener: each is rebuilt here from its parts
    const TALKER_ZID: &str = "8b20917502ee955ac4476e0266340d5c";

    fn talker() -> Node {
        Node {
            domain: 0,
            zid: TALKER_ZID.to_owned(),
            id: 0,
            enclave: "/".to_owned(),
            namespace: "/".to_owned(),
            name: "talker".to_owned(),
            distro: Distro::Jazzy,
        }
    }

    #[test]
    fn keys_and_tokens_are_those_rmw_zenoh_documents() {
        assert_eq!(
            topic_key(0, "/chatter", &STRING, Distro::Jazzy),
            "0/chatter/std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            topic_key(0, "/robot1/chatter", &STRING, Distro::Jazzy),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let listener = Node {
            zid: "aac3178e146ba6f1fc6e6a4085e77f21".to_owned(),
            name: "listener".to_owned(),
            ..talker()
        };
        assert_eq!(
            listener.token(),
            "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
        );
        // the talker's publisher: reliable, volatile, depth 7 (rclcpp's demo sets it)
        let qos = Qos {
            depth: 7,
            ..Qos::DEFAULT
        };
        assert_eq!(
            talker().entity_token(10, Entity::Publisher, "/chatter", &STRING, qos),
            "@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/\
             std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
        );
        // the listener's subscription: reliable, volatile, depth 10
        assert_eq!(
            listener.entity_token(10, Entity::Subscription, "/chatter", &STRING, Qos::DEFAULT),
            "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
             std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
    }

    #[test]
    fn humble_writes_no_type_hash() {
        // rmw_zenoh's Humble release (0.1.9): `TypeHashNotSupported` in keys and tokens
        assert_eq!(
            topic_key(2, "/chatter", &STRING, Distro::Humble),
            "2/chatter/std_msgs::msg::dds_::String_/TypeHashNotSupported"
        );
        let humble = Node {
            distro: Distro::Humble,
            ..talker()
        };
        assert!(
            humble
                .entity_token(10, Entity::Publisher, "/chatter", &STRING, Qos::DEFAULT)
                .ends_with("/std_msgs::msg::dds_::String_/TypeHashNotSupported/::,10:,:,:,,")
        );
    }

    #[test]
    fn qos_is_written_against_rmw_zenohs_defaults() {
        assert_eq!(Qos::DEFAULT.keyexpr(), "::,10:,:,:,,");
        assert_eq!(Qos::SENSOR_DATA.keyexpr(), "2::,5:,:,:,,");
        assert_eq!(Qos::LATCHED.keyexpr(), ":1:,1:,:,:,,");
        let default_depth = Qos {
            depth: 42,
            ..Qos::DEFAULT
        };
        assert_eq!(default_depth.keyexpr(), "::,:,:,:,,");
    }

    #[test]
    fn the_attachment_is_laid_out_as_rmw_zenoh_documents_it() {
        let gid = gid(&talker().token());
        let a = attachment(3, 1_700_000_000_123_456_789, &gid);
        let a = a.to_bytes();
        assert_eq!(a.len(), ATTACHMENT_LEN);
        assert_eq!(i64::from_le_bytes(a[..8].try_into().unwrap()), 3);
        assert_eq!(
            i64::from_le_bytes(a[8..16].try_into().unwrap()),
            1_700_000_000_123_456_789
        );
        assert_eq!((a[16], &a[17..]), (16, &gid[..]));
        // XXH3-128 of the empty input, a published test vector of xxHash
        // (0x99aa06d3014798d86001c324468d497f): low half first
        assert_eq!(
            super::gid(""),
            [
                0x7f, 0x49, 0x8d, 0x46, 0x24, 0xc3, 0x01, 0x60, 0xd8, 0x98, 0x47, 0x01, 0xd3, 0x06,
                0xaa, 0x99
            ]
        );
    }
}
