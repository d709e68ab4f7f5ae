//! A session on the ROS domain: a ROS 2 node as rmw_zenoh makes one (its liveliness token),
//! and publishers that put CDR samples with rmw_zenoh's attachment on its keys, each announced
//! by its own token, so that `ros2 node list`, `ros2 topic list` and `ros2 topic echo` on a
//! host with rmw_zenoh see them.

use std::marker::PhantomData;

use std::time::Duration;

use serde::de::DeserializeOwned;
use zenoh::handlers::{FifoChannel, FifoChannelHandler, RingChannel, RingChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::qos::{CongestionControl, Reliability};
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;
use zenoh_ext::{AdvancedPublisher, AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};

use crate::interface::Interface;
use crate::msg::{RosMessage, RosService};
use crate::wire::{self, Distro, Durability, Entity, Qos};
use crate::{Error, Result, cdr};

/// A ROS 2 node on its own Zenoh session.
#[derive(Debug)]
pub struct Domain {
    session: zenoh::Session,
    node: wire::Node,
    _token: LivelinessToken,
    /// The id of the node's next entity (rmw_zenoh counts a context's entities from 1).
    next_id: u32,
}

impl Domain {
    /// Open a session with `config` (rmw_zenoh's nodes are peers that connect to the router,
    /// `tcp/localhost:7447`, and then to each other) and declare node `name` in `namespace`
    /// (`/` for none) of ROS domain `domain`, on the wire of `distro`'s rmw_zenoh.
    pub async fn open(
        config: zenoh::Config,
        domain: u32,
        distro: Distro,
        namespace: &str,
        name: &str,
    ) -> Result<Domain> {
        let session = zenoh::open(config).await.map_err(Error::Zenoh)?;
        let node = wire::Node {
            domain,
            zid: session.zid().to_string(),
            id: 0,
            enclave: "/".to_owned(),
            namespace: namespace.to_owned(),
            name: name.to_owned(),
            distro,
        };
        let token = session
            .liveliness()
            .declare_token(node.token())
            .await
            .map_err(Error::Zenoh)?;
        Ok(Domain {
            session,
            node,
            _token: token,
            next_id: 1,
        })
    }

    /// The node as its token describes it.
    pub fn node(&self) -> &wire::Node {
        &self.node
    }

    /// A publisher of `topic` (a fully qualified name, `/joint_states`) with `qos`, made as
    /// rmw_zenoh makes it: a Zenoh advanced publisher, reliable or best effort as asked, that
    /// drops samples rather than block when a subscriber falls behind (rmw_zenoh blocks only
    /// for `KEEP_ALL`); a transient-local one keeps its last `depth` samples for subscribers
    /// that come later (a cache they query, announced through liveliness), and a reliable one
    /// of those sends a sporadic heartbeat every 500 ms so that they can tell a sample missed.
    pub async fn publisher<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: Qos,
    ) -> Result<Publisher<M>> {
        let (key, token_key) = self.entity(Entity::Publisher, topic, M::INTERFACE, qos);
        let reliability = match qos.reliability {
            wire::Reliability::Reliable => Reliability::Reliable,
            wire::Reliability::BestEffort => Reliability::BestEffort,
        };
        let mut builder = self
            .session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Drop)
            .reliability(reliability)
            .advanced();
        if qos.durability == Durability::TransientLocal {
            builder = builder
                .cache(CacheConfig::default().max_samples(qos.depth))
                .publisher_detection();
            if qos.reliability == wire::Reliability::Reliable {
                builder = builder.sample_miss_detection(
                    MissDetectionConfig::default().sporadic_heartbeat(Duration::from_millis(500)),
                );
            }
        }
        let publisher = builder.await.map_err(Error::Zenoh)?;
        let token = self.token(&token_key).await?;
        Ok(Publisher {
            gid: wire::gid(&token_key),
            publisher,
            _token: token,
            sequence: 1,
            payload: Vec::new(),
            _message: PhantomData,
        })
    }

    /// A new entity of the node: the key of its topic and its liveliness token.
    fn entity(
        &mut self,
        entity: Entity,
        topic: &str,
        interface: &Interface,
        qos: Qos,
    ) -> (String, String) {
        let id = self.next_id;
        self.next_id += 1;
        let key = self.node.topic_key(topic, interface);
        let token = self.node.entity_token(id, entity, topic, interface, qos);
        (key, token)
    }

    /// Declare an entity's liveliness token, once the entity itself is declared (as rmw_zenoh
    /// orders them: a token never announces an entity that is not there yet).
    async fn token(&self, token_key: &str) -> Result<LivelinessToken> {
        self.session
            .liveliness()
            .declare_token(token_key)
            .await
            .map_err(Error::Zenoh)
    }

    /// A subscription to `topic` with `qos` as rmw_zenoh makes one (the liveliness token that
    /// `ros2 topic info` counts, a Zenoh subscriber on the topic's key), its samples queued up
    /// to `qos.depth` (the oldest dropped beyond: a keep-last history).
    pub async fn subscription<M: RosMessage + DeserializeOwned>(
        &mut self,
        topic: &str,
        qos: Qos,
    ) -> Result<Subscription<M>> {
        let (key, token_key) = self.entity(Entity::Subscription, topic, M::INTERFACE, qos);
        let subscriber = self
            .session
            .declare_subscriber(key)
            .with(RingChannel::new(qos.depth.max(1)))
            .await
            .map_err(Error::Zenoh)?;
        let token = self.token(&token_key).await?;
        Ok(Subscription {
            subscriber,
            _token: token,
            _message: PhantomData,
        })
    }

    /// A server of service `name` (a fully qualified name, `/arm/_action/send_goal`) as
    /// rmw_zenoh makes one: a complete queryable on the service's key, announced by its token;
    /// requests are queued up to `qos.depth` (beyond, Zenoh's channel blocks the session's
    /// callback as rmw_zenoh's does not: the server must keep up).
    pub async fn service_server<S: RosService>(
        &mut self,
        name: &str,
        qos: Qos,
    ) -> Result<ServiceServer<S>> {
        let (key, token_key) = self.entity(Entity::ServiceServer, name, &S::SERVICE.service, qos);
        let queryable = self
            .session
            .declare_queryable(key.clone())
            .complete(true)
            .with(FifoChannel::new(qos.depth.max(1)))
            .await
            .map_err(Error::Zenoh)?;
        let token = self.token(&token_key).await?;
        Ok(ServiceServer {
            key,
            queryable,
            _token: token,
            _service: PhantomData,
        })
    }

    /// Close the session: its tokens vanish, and with them the node from the ROS graph.
    pub async fn close(self) -> Result<()> {
        self.session.close().await.map_err(Error::Zenoh)
    }
}

/// A subscription to messages `M` on the ROS domain.
#[derive(Debug)]
pub struct Subscription<M> {
    subscriber: Subscriber<RingChannelHandler<Sample>>,
    _token: LivelinessToken,
    _message: PhantomData<fn() -> M>,
}

impl<M: RosMessage + DeserializeOwned> Subscription<M> {
    /// The next sample, decoded (`Err` for one that does not decode: its CDR and why), or `None`
    /// once the session closed.
    pub async fn recv(&self) -> Option<Result<M>> {
        let sample = self.subscriber.recv_async().await.ok()?;
        Some(cdr::decode(&sample.payload().to_bytes()))
    }
}

/// A server of service `S` on the ROS domain.
#[derive(Debug)]
pub struct ServiceServer<S> {
    key: String,
    queryable: Queryable<FifoChannelHandler<Query>>,
    _token: LivelinessToken,
    _service: PhantomData<fn() -> S>,
}

impl<S: RosService> ServiceServer<S> {
    /// The next request, decoded, or `None` once the session closed. A request that does not
    /// decode, or comes without rmw_zenoh's attachment (its client could not match a reply to
    /// it), is `Err` and gets no reply.
    pub async fn recv(&self) -> Option<Result<Request<S>>> {
        let query = self.queryable.recv_async().await.ok()?;
        let Some((sequence, _, gid)) = query.attachment().and_then(wire::parse_attachment) else {
            return Some(Err(Error::Attachment {
                key: self.key.clone(),
            }));
        };
        let payload = query.payload().map(|p| p.to_bytes()).unwrap_or_default();
        Some(cdr::decode(&payload).map(|request| Request {
            request,
            key: self.key.clone(),
            query,
            sequence,
            gid,
        }))
    }
}

/// A request to a service `S`, to be answered once.
#[derive(Debug)]
pub struct Request<S: RosService> {
    /// The request, decoded.
    pub request: S::Request,
    key: String,
    query: Query,
    sequence: i64,
    gid: [u8; 16],
}

impl<S: RosService> Request<S> {
    /// Reply with `response`, the request's sequence number and its client's GID in the
    /// attachment (as rmw_zenoh's `send_response`), stamped now.
    pub async fn reply(self, response: &S::Response) -> Result<()> {
        let mut payload = Vec::new();
        cdr::encode(response, &mut payload)?;
        let now = tellegen_transport::unix_now_ns() as i64;
        self.query
            .reply(self.key, payload)
            .attachment(wire::attachment(self.sequence, now, &self.gid))
            .await
            .map_err(Error::Zenoh)
    }
}

/// A publisher of messages `M` on the ROS domain.
#[derive(Debug)]
pub struct Publisher<M> {
    publisher: AdvancedPublisher<'static>,
    _token: LivelinessToken,
    gid: [u8; 16],
    /// The next sample's sequence number (rmw_zenoh counts from 1).
    sequence: i64,
    /// The last sample's payload, whose capacity the next reuses.
    payload: Vec<u8>,
    _message: PhantomData<fn(&M)>,
}

impl<M: RosMessage> Publisher<M> {
    /// Its GID (what `ros2 topic info --verbose` shows).
    pub fn gid(&self) -> [u8; 16] {
        self.gid
    }

    /// Publish `message`, stamped `source_timestamp_ns` (nanoseconds since the Unix epoch) in
    /// its attachment.
    pub async fn put(&mut self, message: &M, source_timestamp_ns: i64) -> Result<()> {
        cdr::encode(message, &mut self.payload)?;
        let attachment = wire::attachment(self.sequence, source_timestamp_ns, &self.gid);
        self.sequence += 1;
        self.publisher
            .put(self.payload.as_slice())
            .attachment(attachment)
            .await
            .map_err(Error::Zenoh)
    }
}
