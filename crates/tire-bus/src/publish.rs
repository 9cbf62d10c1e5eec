//! Iceoryx2 services of the daemon: the estimate and status publish-subscribe services, each
//! with an event service of the same name so subscribers can sleep until something arrives.
//!
//! The service builders live here once, so that the daemon, the Rust example and the tests
//! open the services with the same quality-of-service settings ([`crate::payload::qos`]);
//! `python/tirefriction/ipc.py` repeats the same numbers.

use core::cell::Cell;
use core::mem::MaybeUninit;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::{LoanError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use iceoryx2::service::service_name::ServiceNameError;

use crate::payload::{DaemonStatus, EVENT_ESTIMATE, EVENT_STATUS, EstimatePayload, qos};

/// Iceoryx2 set-up failed; every variant names the service.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// The service name is not a valid iceoryx2 name.
    #[error("invalid iceoryx2 service name {name:?}: {source:?}")]
    ServiceName {
        /// The rejected name.
        name: String,
        /// Why.
        source: ServiceNameError,
    },
    /// Opening or creating the publish-subscribe service failed (often: another process
    /// created it with different settings or payload type).
    #[error("cannot open publish-subscribe service {service:?}: {source}")]
    PubSub {
        /// Service name.
        service: String,
        /// Iceoryx2's reason.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Opening or creating the event service failed.
    #[error("cannot open event service {service:?}: {source}")]
    Event {
        /// Service name.
        service: String,
        /// Iceoryx2's reason.
        source: EventOpenOrCreateError,
    },
    /// The publisher port could not be created (e.g. a second daemon on the same service:
    /// the service allows one publisher).
    #[error("cannot create publisher on {service:?} (is another tire-daemon running?): {source}")]
    Publisher {
        /// Service name.
        service: String,
        /// Iceoryx2's reason.
        source: PublisherCreateError,
    },
    /// The notifier port could not be created.
    #[error("cannot create notifier on {service:?}: {source}")]
    Notifier {
        /// Service name.
        service: String,
        /// Iceoryx2's reason.
        source: NotifierCreateError,
    },
    /// The subscriber port could not be created.
    #[error("cannot create subscriber on {service:?}: {source}")]
    Subscriber {
        /// Service name.
        service: String,
        /// Iceoryx2's reason.
        source: SubscriberCreateError,
    },
    /// The listener port could not be created.
    #[error("cannot create listener on {service:?}: {source:?}")]
    Listener {
        /// Service name.
        service: String,
        /// Iceoryx2's reason.
        source: iceoryx2::port::listener::ListenerCreateError,
    },
}

/// A sample could not be loaned or sent. Counted by the daemon, never fatal: a subscriber
/// problem must not stop the estimates for everyone else.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SendFailure {
    /// No free sample in the publisher's pool.
    #[error("loan failed: {0}")]
    Loan(LoanError),
    /// Delivery failed.
    #[error("send failed: {0}")]
    Send(SendError),
}

fn service_name(name: &str) -> Result<ServiceName, PublishError> {
    ServiceName::new(name).map_err(|source| PublishError::ServiceName {
        name: name.to_owned(),
        source,
    })
}

/// Opens (or creates) the estimate publish-subscribe service with the shared settings.
pub fn estimate_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<publish_subscribe::PortFactory<ipc::Service, EstimatePayload, ()>, PublishError> {
    pubsub_service(node, name, qos::SUBSCRIBER_BUFFER_SIZE, qos::HISTORY_SIZE)
}

/// Opens (or creates) the status publish-subscribe service with the shared settings.
pub fn status_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<publish_subscribe::PortFactory<ipc::Service, DaemonStatus, ()>, PublishError> {
    pubsub_service(
        node,
        name,
        qos::STATUS_BUFFER_SIZE,
        qos::STATUS_HISTORY_SIZE,
    )
}

/// Both publish-subscribe services: only buffer and history differ between them.
fn pubsub_service<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
    buffer_size: usize,
    history_size: usize,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, PublishError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        // A slow subscriber loses its oldest samples (it sees the sequence jump); the
        // publisher never blocks the real-time loop.
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(buffer_size)
        .history_size(history_size)
        .subscriber_max_borrowed_samples(qos::SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|source| PublishError::PubSub {
            service: name.to_owned(),
            source,
        })
}

/// Opens (or creates) the event service that accompanies a publish-subscribe service.
pub fn event_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<event::PortFactory<ipc::Service>, PublishError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_listeners(qos::MAX_LISTENERS)
        .max_notifiers(qos::MAX_NOTIFIERS)
        .max_nodes(qos::MAX_NODES)
        .event_id_max_value(qos::EVENT_ID_MAX_VALUE)
        .open_or_create()
        .map_err(|source| PublishError::Event {
            service: name.to_owned(),
            source,
        })
}

/// Subscriber side: a subscriber with the shared buffer size plus a listener on the
/// accompanying event service.
pub struct EstimateSubscriber {
    /// Receives [`EstimatePayload`]s.
    pub subscriber: Subscriber<ipc::Service, EstimatePayload, ()>,
    /// Wakes up when the daemon notified [`EVENT_ESTIMATE`].
    pub listener: Listener<ipc::Service>,
    _service: publish_subscribe::PortFactory<ipc::Service, EstimatePayload, ()>,
    _event: event::PortFactory<ipc::Service>,
}

impl EstimateSubscriber {
    /// Opens the estimate service `name` and its event service.
    pub fn new(node: &Node<ipc::Service>, name: &str) -> Result<Self, PublishError> {
        let service = estimate_service(node, name)?;
        let event = event_service(node, name)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(qos::SUBSCRIBER_BUFFER_SIZE)
            .create()
            .map_err(|source| PublishError::Subscriber {
                service: name.to_owned(),
                source,
            })?;
        let listener =
            event
                .listener_builder()
                .create()
                .map_err(|source| PublishError::Listener {
                    service: name.to_owned(),
                    source,
                })?;
        Ok(Self {
            subscriber,
            listener,
            _service: service,
            _event: event,
        })
    }

    /// Waits up to `timeout` for a notification, then returns everything received.
    pub fn wait_and_receive(&self, timeout: Duration) -> Vec<EstimatePayload> {
        // The event only wakes us; the samples are drained below whether it fired or not, so
        // a notification lost to a race costs at most one timeout of latency.
        let _ = self.listener.timed_wait(|_| {}, timeout);
        let mut out = Vec::new();
        while let Ok(Some(sample)) = self.subscriber.receive() {
            out.push(*sample);
        }
        out
    }
}

/// Subscriber side of the status service.
pub struct StatusSubscriber {
    /// Receives [`DaemonStatus`].
    pub subscriber: Subscriber<ipc::Service, DaemonStatus, ()>,
    _service: publish_subscribe::PortFactory<ipc::Service, DaemonStatus, ()>,
}

impl StatusSubscriber {
    /// Opens the status service `name`.
    pub fn new(node: &Node<ipc::Service>, name: &str) -> Result<Self, PublishError> {
        let service = status_service(node, name)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(qos::STATUS_BUFFER_SIZE)
            .create()
            .map_err(|source| PublishError::Subscriber {
                service: name.to_owned(),
                source,
            })?;
        Ok(Self {
            subscriber,
            _service: service,
        })
    }

    /// The newest status received since the last call, if any.
    pub fn latest(&self) -> Option<DaemonStatus> {
        let mut last = None;
        while let Ok(Some(sample)) = self.subscriber.receive() {
            last = Some(*sample);
        }
        last
    }
}

/// A loaned, not yet written estimate sample.
type EstimateLoan = SampleMutUninit<ipc::Service, MaybeUninit<EstimatePayload>, ()>;

/// The daemon's publishing side: ports are created at start-up, so publishing allocates
/// nothing.
pub struct DaemonPublisher {
    /// The sample the next estimate is written into, loaned ahead by
    /// [`prepare_estimate`](Self::prepare_estimate). Declared before the publisher, so that
    /// it goes back to the pool before the port is dropped.
    next_estimate: Cell<Option<EstimateLoan>>,
    estimates: Publisher<ipc::Service, EstimatePayload, ()>,
    estimate_notifier: Notifier<ipc::Service>,
    status: Publisher<ipc::Service, DaemonStatus, ()>,
    status_notifier: Notifier<ipc::Service>,
    _estimate_service: publish_subscribe::PortFactory<ipc::Service, EstimatePayload, ()>,
    _estimate_event: event::PortFactory<ipc::Service>,
    _status_service: publish_subscribe::PortFactory<ipc::Service, DaemonStatus, ()>,
    _status_event: event::PortFactory<ipc::Service>,
}

impl DaemonPublisher {
    /// Creates the services and the publisher/notifier ports.
    pub fn new(
        node: &Node<ipc::Service>,
        estimate_name: &str,
        status_name: &str,
    ) -> Result<Self, PublishError> {
        let estimate_service = estimate_service(node, estimate_name)?;
        let estimate_event = event_service(node, estimate_name)?;
        let status_service = status_service(node, status_name)?;
        let status_event = event_service(node, status_name)?;
        let publisher = |name: &str, source| PublishError::Publisher {
            service: name.to_owned(),
            source,
        };
        let notifier = |name: &str, source| PublishError::Notifier {
            service: name.to_owned(),
            source,
        };
        let estimates = estimate_service
            .publisher_builder()
            // Our own loans: the next estimate's sample (held between estimates by
            // `prepare_estimate`) and one taken by `publish_estimate` when none is held.
            .max_loaned_samples(2)
            .create()
            .map_err(|e| publisher(estimate_name, e))?;
        Ok(Self {
            next_estimate: Cell::new(None),
            estimates,
            estimate_notifier: estimate_event
                .notifier_builder()
                .create()
                .map_err(|e| notifier(estimate_name, e))?,
            status: status_service
                .publisher_builder()
                .max_loaned_samples(2)
                .create()
                .map_err(|e| publisher(status_name, e))?,
            status_notifier: status_event
                .notifier_builder()
                .create()
                .map_err(|e| notifier(status_name, e))?,
            _estimate_service: estimate_service,
            _estimate_event: estimate_event,
            _status_service: status_service,
            _status_event: status_event,
        })
    }

    /// Publishes one estimate and wakes the listeners.
    ///
    /// The estimate goes into the sample [`prepare_estimate`](Self::prepare_estimate) loaned
    /// beforehand, when there is one, so that the path from an estimate to its subscribers is
    /// a write, the send and the notification; otherwise it loans its own.
    pub fn publish_estimate(&self, estimate: &EstimatePayload) -> Result<(), SendFailure> {
        let sample = match self.next_estimate.take() {
            Some(sample) => sample,
            None => self.estimates.loan_uninit().map_err(SendFailure::Loan)?,
        };
        sample
            .write_payload(*estimate)
            .send()
            .map_err(SendFailure::Send)?;
        // A failed notification only delays a waiting subscriber until its timeout.
        let _ = self
            .estimate_notifier
            .notify_with_custom_event_id(EventId::new(EVENT_ESTIMATE));
        Ok(())
    }

    /// Loans the sample the next estimate will be written into, unless one is held already;
    /// call it off the estimates' path (the daemon does before each wait for input).
    ///
    /// A loan reads the pool's and the subscribers' shared queues: after tens of milliseconds
    /// of other work they are cold, and right after a send the subscriber is using them, so
    /// inside [`publish_estimate`](Self::publish_estimate) a loan cost ~9 µs on average at pass
    /// rate on the bench box (`latency-publisher pipeline`, loan timed apart). A failed loan
    /// is not an error here: the next estimate then loans its own, and reports the failure.
    pub fn prepare_estimate(&self) {
        let held = self.next_estimate.take();
        self.next_estimate
            .set(held.or_else(|| self.estimates.loan_uninit().ok()));
    }

    /// Publishes one status and wakes the listeners.
    pub fn publish_status(&self, status: &DaemonStatus) -> Result<(), SendFailure> {
        let sample = self.status.loan_uninit().map_err(SendFailure::Loan)?;
        sample
            .write_payload(*status)
            .send()
            .map_err(SendFailure::Send)?;
        let _ = self
            .status_notifier
            .notify_with_custom_event_id(EventId::new(EVENT_STATUS));
        Ok(())
    }
}
