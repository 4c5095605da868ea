# Intercept self-play across containers: one server, an evader trainer and an
# interceptor trainer, each in its own container.
#
#   docker compose -f docker/compose.yaml up --build
#   docker compose -f docker/compose.yaml logs -f evader interceptor
#   docker compose -f docker/compose.yaml cp evader:/results ./results/compose-evader
#   docker compose -f docker/compose.yaml down          # add -v to drop the volumes
#
# How the two trainers meet: the evader runs
# `python -m uavsim.train --role evader --create-session`, which creates the
# intercept session (the interceptor role left to an agent) and prints
# `session: <ticket>`, the session's join ticket (`<session_id>:<join_secret>`;
# the server lets no one join by the bare id); `uavsim-selfplay-session
# publish` relays its output and writes the ticket to /run/uavsim/session-id
# on the shared `selfplay` volume. The interceptor's `uavsim-selfplay-session
# await` waits until that ticket names a live session whose interceptor role
# is free, then the interceptor trainer joins it with `--session <ticket>`.
# Both pass the same --num-worlds and --seed (as uavsim.train asks) and step
# in lockstep through the server's tick barrier.
#
# Each `up` starts a new run: the trainers pass --overwrite, so the previous
# run's files in the `results` volume are replaced (copy them out first to
# keep them: `docker compose cp evader:/results ./results`).
#
# Settings (environment or an .env file next to this file):
#   ALGO=sac|td3|ddpg  NUM_WORLDS=64  SEED=1  MAX_EPISODES=2000  UAVSIM_PORT=50051

name: uavsim-selfplay

x-trainer: &trainer
  build:
    context: ..
    dockerfile: docker/trainer.Dockerfile
  image: uavsim-trainer:local
  environment:
    UAVSIM_ADDRESS: server:50051
    ALGO: ${ALGO:-sac}
    NUM_WORLDS: ${NUM_WORLDS:-64}
    SEED: ${SEED:-1}
    MAX_EPISODES: ${MAX_EPISODES:-2000}
  volumes:
    - selfplay:/run/uavsim
    - results:/results
  restart: "no"

services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: uavsim-server:local
    environment:
      UAVSIM_LISTEN: 0.0.0.0:50051
      UAVSIM_LOG_FORMAT: text
      # The learners pause between ticks for gradient steps and checkpoints:
      # give a tick's partner more time than the default 10 s.
      UAVSIM_BARRIER_DEADLINE: "120"
      UAVSIM_SESSION_TTL: "1800"
    ports:
      # On the host's loopback only; trainers outside compose can use
      # 127.0.0.1:${UAVSIM_PORT:-50051}.
      - "127.0.0.1:${UAVSIM_PORT:-50051}:50051"
    # The image's HEALTHCHECK (`uavsim-server healthcheck`) gates the trainers.
    restart: unless-stopped
    stop_grace_period: 15s

  evader:
    <<: *trainer
    depends_on:
      server:
        condition: service_healthy
    command:
      - sh
      - -c
      - >-
        exec uavsim-selfplay-session publish --file /run/uavsim/session-id --
        python -m uavsim.train
        --algo "$$ALGO" --scenario intercept --role evader --create-session
        --num-worlds "$$NUM_WORLDS" --seed "$$SEED" --max-episodes "$$MAX_EPISODES"
        --address "$$UAVSIM_ADDRESS" --out /results/evader --no-progress --overwrite

  interceptor:
    <<: *trainer
    depends_on:
      server:
        condition: service_healthy
      evader:
        condition: service_started
    command:
      - sh
      - -c
      - >-
        ticket=$$(uavsim-selfplay-session await --file /run/uavsim/session-id --role interceptor --timeout 900) || exit 1;
        echo "joining session $${ticket%%:*}";
        exec python -m uavsim.train
        --algo "$$ALGO" --scenario intercept --role interceptor --session "$$ticket"
        --num-worlds "$$NUM_WORLDS" --seed "$$SEED" --max-episodes "$$MAX_EPISODES"
        --address "$$UAVSIM_ADDRESS" --out /results/interceptor --no-progress --overwrite

volumes:
  selfplay:
  results:
