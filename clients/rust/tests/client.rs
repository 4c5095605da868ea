//! The client against an in-process server: lifecycle, specs, errors,
//! streams, two-agent ticks.

mod common;

use std::time::Duration;

use common::TestServer;
use uavsim_client::{
    AutoresetMode, Client, ClientOptions, Code, Error, ObservationScaling, Outcome, OutcomeExt,
    ReplyBody, Role, Scenario, SessionConfig,
};

fn fly(n: u32, seed: u64) -> SessionConfig {
    SessionConfig::new(Scenario::FlyToPoint)
        .num_worlds(n)
        .seed(seed)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_info_reports_protocol_and_limits() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let info = client.server_info().await.unwrap();
    assert_eq!(info.protocol_version, uavsim_client::PROTOCOL_VERSION);
    assert!(
        info.has_capability("step_stream"),
        "{:?}",
        info.capabilities
    );
    assert!(info.scenarios.contains(&Scenario::Intercept));
    let limits = info.limits.expect("limits");
    assert!(limits.max_worlds_per_session >= 1);
    assert!(limits.barrier_deadline > Duration::ZERO);
    assert!(!info.default_config_json.is_empty());
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn create_join_reset_step_leave_close() {
    let srv = TestServer::start().await;
    let client = Client::connect(format!("http://{}", srv.addr))
        .await
        .unwrap();
    let session = client
        .create_session(fly(4, 11).label("lifecycle"))
        .await
        .unwrap();
    let spec = session.spec().clone();
    assert_eq!(spec.scenario, Scenario::FlyToPoint);
    assert_eq!(
        (spec.num_worlds, spec.observation_size, spec.action_size),
        (4, 13, 2)
    );
    assert_eq!(spec.seed, 11);
    assert!(spec.control_period > 0.0);
    let evader = spec.role(Role::Evader).expect("evader spec");
    assert!(evader.agent_controlled);
    let names: Vec<&str> = evader
        .observation
        .names
        .iter()
        .map(String::as_str)
        .collect();
    assert_eq!(names, uavsim::OBSERVATION_NAMES.to_vec());
    assert_eq!(evader.observation.low.len(), 13);
    assert_eq!(evader.action.len(), 2);
    assert_eq!(evader.observation.index_of(names[5]), Some(5));

    let listed = client.list_sessions().await.unwrap();
    assert!(listed
        .iter()
        .any(|s| s.session_id == session.id() && s.label == "lifecycle"));

    let agent = session.join(Role::Evader).await.unwrap();
    assert_eq!(agent.role(), Role::Evader);
    assert_eq!(
        session.info().await.unwrap().joined_roles,
        vec![Role::Evader]
    );

    let reset = agent.reset(None, None).await.unwrap();
    assert_eq!(reset.observations.len(), 4 * 13);
    assert_eq!(reset.dt_min.len(), 4);
    assert!(
        reset.dt_min.iter().all(|&d| d.is_finite() && d > 0.0),
        "{:?}",
        reset.dt_min
    );
    assert_eq!(reset.obs(3), &reset.observations[39..52]);

    let mut last_tick = reset.tick;
    for k in 1..=5u32 {
        let out = agent.step(&[0.6; 8]).await.unwrap();
        assert_eq!(out.num_worlds(), 4);
        assert_eq!(out.observations.len(), 52);
        assert_eq!(out.dt_min.len(), 4);
        assert!(
            out.outcome.iter().all(|o| o.is_running()),
            "{:?}",
            out.outcome
        );
        assert!(out.terminated.iter().chain(&out.truncated).all(|&f| !f));
        assert_eq!(out.episode_steps, vec![k; 4]);
        assert!(out.tick > last_tick);
        last_tick = out.tick;
        assert!(out.final_observations.is_empty());
    }
    let info = client.get_session(session.id()).await.unwrap();
    assert!(info.ticks >= 6, "ticks {}", info.ticks);

    // Reset one world with a fresh seed: the others keep their state.
    let before = agent.step(&[0.6; 8]).await.unwrap();
    let masked = agent
        .reset(Some(&[false, true, false, false]), Some(99))
        .await
        .unwrap();
    assert_eq!(masked.obs(0), before.obs(0));
    assert_ne!(masked.obs(1), before.obs(1));

    agent.leave().await.unwrap();
    assert!(session.info().await.unwrap().joined_roles.is_empty());
    let id = session.id().to_string();
    session.close().await.unwrap();
    let err = client.get_session(&id).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound, "{err}");
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_seed_same_trajectory() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let mut runs = Vec::new();
    for _ in 0..2 {
        let s = client.create_session(fly(3, 5)).await.unwrap();
        let a = s.join(Role::Evader).await.unwrap();
        let mut obs = a.reset(None, None).await.unwrap().observations;
        for _ in 0..10 {
            obs = a
                .step(&[0.55, 0.62, 0.6, 0.6, 0.7, 0.5])
                .await
                .unwrap()
                .observations;
        }
        runs.push(obs);
        s.close().await.unwrap();
    }
    assert_eq!(runs[0], runs[1]);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_errors_keep_code_and_message() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();

    let e = client
        .create_session(SessionConfig::new(Scenario::Unspecified))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    assert!(matches!(e, Error::Status(_)));
    let e = client.create_session(fly(0, 0)).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    let e = client
        .create_session(fly(1, 0).setting("no.such.path", "1"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    assert!(
        e.message().contains("no.such.path"),
        "message names the path: {e}"
    );
    let e = client
        .create_session(fly(1, 0).agent_roles([Role::Interceptor]))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");

    let e = client.get_session("no-such-session").await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "{e}");
    assert!(!e.message().is_empty());
    let e = client.open_session("no-such-session").await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound);

    let session = client.create_session(fly(2, 1)).await.unwrap();
    let e = session.join(Role::Interceptor).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    let agent = session.join(Role::Evader).await.unwrap();
    let e = session.join(Role::Evader).await.unwrap_err();
    assert_eq!(e.code(), Code::AlreadyExists, "{e}");

    // Stepping before the first reset is not possible yet.
    let e = agent.step(&[0.5; 4]).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition, "{e}");
    agent.reset(None, None).await.unwrap();
    let e = agent.step(&[0.5, 0.5, 1.5, 0.5]).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    assert!(e.message().contains("actions"), "names the field: {e}");
    let e = agent.step(&[0.5, f64::NAN, 0.5, 0.5]).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    let e = agent.step(&[0.5; 3]).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    let e = agent.reset(Some(&[true]), None).await.unwrap_err();
    assert_eq!(
        e.code(),
        Code::InvalidArgument,
        "mask of the wrong length: {e}"
    );
    // A valid step still works after the rejected ones.
    agent.step(&[0.5; 4]).await.unwrap();

    let stale = agent.clone();
    session.clone().close().await.unwrap();
    let e = stale.step(&[0.5; 4]).await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "{e}");
    let e = session.close().await.unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "{e}");
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connect_errors() {
    // A port nobody listens on: bind one, then free it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let e = Client::connect(format!("127.0.0.1:{port}"))
        .await
        .unwrap_err();
    assert!(matches!(e, Error::Transport(_)), "{e:?}");
    assert_eq!(e.code(), Code::Unavailable);
    let e = Client::connect("not a uri at all\n").await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    let e = Client::connect_with(
        "127.0.0.1:1",
        ClientOptions::default().tls(Default::default()),
    )
    .await
    .unwrap_err();
    if cfg!(not(feature = "tls")) {
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bearer_token_is_sent_and_accepted() {
    // The server does not check tokens yet; a client with one must still work.
    let srv = TestServer::start().await;
    let client = Client::connect_with(&srv.addr, ClientOptions::default().bearer_token("t0k3n"))
        .await
        .unwrap();
    assert_eq!(
        client.server_info().await.unwrap().protocol_version,
        "uavsim.v1"
    );
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stream_pipelines_in_order_and_matches_unary() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let actions: Vec<f64> = (0..6).map(|i| 0.5 + 0.03 * i as f64).collect();

    let s1 = client.create_session(fly(3, 21)).await.unwrap();
    let a1 = s1.join(Role::Evader).await.unwrap();
    let mut stream = a1.stream().await.unwrap();
    let rid = stream.send_reset(None, None).await.unwrap();
    let mut ids = vec![rid];
    for _ in 0..8 {
        ids.push(stream.send_step(&actions).await.unwrap());
    }
    assert_eq!(stream.in_flight(), 9);
    let first = stream.recv().await.unwrap();
    assert_eq!(first.request_id, ids[0]);
    assert!(matches!(first.result, Ok(ReplyBody::Reset(_))));
    let mut streamed = Vec::new();
    for id in &ids[1..] {
        let r = stream.recv().await.unwrap();
        assert_eq!(r.request_id, *id);
        match r.result.unwrap() {
            ReplyBody::Step(s) => streamed.push(s),
            other => panic!("expected a step, got {other:?}"),
        }
    }
    assert!(streamed.windows(2).all(|w| w[1].tick > w[0].tick));

    // A rejected request gets its own error reply; the stream stays open.
    stream
        .send_step(&[0.5, 2.0, 0.5, 0.5, 0.5, 0.5])
        .await
        .unwrap();
    stream.send_step(&actions).await.unwrap();
    let bad = stream.recv().await.unwrap();
    let e = bad.result.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument, "{e}");
    assert!(e.message().contains("actions"), "{e}");
    let after = stream.recv_step().await.unwrap();
    assert_eq!(after.episode_steps, vec![9; 3]);
    // step() convenience, and finish() draining what is left.
    stream.step(&actions).await.unwrap();
    stream.send_step(&actions).await.unwrap();
    let rest = stream.finish().await.unwrap();
    assert_eq!(rest.len(), 1);
    assert!(rest[0].result.is_ok());

    // The same seed stepped with unary calls gives the same trajectory.
    let s2 = client.create_session(fly(3, 21)).await.unwrap();
    let a2 = s2.join(Role::Evader).await.unwrap();
    a2.reset(None, None).await.unwrap();
    for s in &streamed {
        let u = a2.step(&actions).await.unwrap();
        assert_eq!(u.observations, s.observations);
        assert_eq!(u.rewards, s.rewards);
    }
    s1.close().await.unwrap();
    s2.close().await.unwrap();
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stream_on_a_closed_session_reports_errors() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let s = client.create_session(fly(1, 2)).await.unwrap();
    let a = s.join(Role::Evader).await.unwrap();
    let mut stream = a.stream().await.unwrap();
    stream.reset(None, None).await.unwrap();
    client.close_session(s.id()).await.unwrap();
    stream.send_step(&[0.5, 0.5]).await.unwrap();
    match stream.recv().await {
        Ok(reply) => assert_eq!(reply.result.unwrap_err().code(), Code::NotFound),
        Err(e) => assert!(
            matches!(e.code(), Code::NotFound | Code::Aborted | Code::Unavailable),
            "{e}"
        ),
    }
    assert_eq!(
        stream.recv().await.unwrap_err().code(),
        Code::InvalidArgument,
        "nothing in flight"
    );
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_agents_tick_together_and_time_out_alone() {
    let srv = TestServer::start_with(|c| c.barrier_deadline = Duration::from_millis(300)).await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let session = client
        .create_session(
            SessionConfig::new(Scenario::Intercept)
                .num_worlds(2)
                .seed(4)
                .autoreset(AutoresetMode::SameStep)
                .scaling(ObservationScaling::Raw),
        )
        .await
        .unwrap();
    assert_eq!(
        session.spec().agent_roles().collect::<Vec<_>>(),
        vec![Role::Evader, Role::Interceptor]
    );
    let ev = session.join(Role::Evader).await.unwrap();
    let int = session.join(Role::Interceptor).await.unwrap();
    let (r1, r2) = tokio::join!(ev.reset(None, None), int.reset(None, None));
    let (r1, r2) = (r1.unwrap(), r2.unwrap());
    assert_eq!(r1.tick, r2.tick);
    assert_ne!(
        r1.observations, r2.observations,
        "each role gets its own view"
    );

    // Alone in a tick: DEADLINE_EXCEEDED, nothing advanced, may retry.
    let e = ev.step(&[0.6; 4]).await.unwrap_err();
    assert_eq!(e.code(), Code::DeadlineExceeded, "{e}");
    assert!(e.is_retryable_tick_timeout());
    let (s1, s2) = tokio::join!(ev.step(&[0.6; 4]), int.step(&[0.6; 4]));
    let (s1, s2) = (s1.unwrap(), s2.unwrap());
    assert_eq!(s1.tick, s2.tick);
    assert_eq!(s1.episode_steps, vec![1, 1]);
    assert_eq!(s1.outcome, s2.outcome);
    assert!(s1.outcome.iter().all(|o| *o == Outcome::Running));

    // The partner leaving aborts a waiting agent.
    let waiting = tokio::spawn({
        let ev = ev.clone();
        async move { ev.step(&[0.6; 4]).await }
    });
    tokio::time::sleep(Duration::from_millis(50)).await;
    int.leave().await.unwrap();
    let e = waiting.await.unwrap().unwrap_err();
    assert!(
        matches!(e.code(), Code::Aborted | Code::DeadlineExceeded),
        "{e}"
    );
    session.close().await.unwrap();
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_step_autoreset_reports_final_observations() {
    let srv = TestServer::start().await;
    let client = Client::connect(&srv.addr).await.unwrap();
    let session = client
        .create_session(fly(4, 8).autoreset(AutoresetMode::SameStep))
        .await
        .unwrap();
    let agent = session.join(Role::Evader).await.unwrap();
    agent.reset(None, None).await.unwrap();
    // Full thrust on one rotor spins the UAV past the spin limit quickly.
    let mut ended = None;
    for _ in 0..400 {
        let out = agent
            .step(&[1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0])
            .await
            .unwrap();
        assert_eq!(out.final_observations.len(), 4 * 13);
        if let Some(i) = (0..4).find(|&i| out.done(i)) {
            ended = Some((i, out));
            break;
        }
    }
    let (i, out) = ended.expect("an episode ends within 400 steps");
    assert!(out.outcome[i].is_terminal(), "{:?}", out.outcome[i]);
    assert!(out.was_reset(i));
    assert_ne!(out.final_obs(i).unwrap(), out.obs(i));
    assert_eq!(out.final_dt_min.len(), 4);
    session.close().await.unwrap();
    srv.stop().await;
}
