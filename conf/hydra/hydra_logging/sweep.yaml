# Logging of the sweep's driver process (S9): Hydra's default console format, with our sweeper's
# pre-flight, progress and summary lines at INFO, and the launchers' per-job lines ("#17 : env=..."
# for every one of the 1350 jobs of the paper grid) only from WARNING up.
version: 1
formatters:
  simple:
    format: "[%(asctime)s][HYDRA] %(message)s"
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
root:
  level: INFO
  handlers: [console]
loggers:
  hydra_plugins.hydra_joblib_launcher:
    level: WARNING
  hydra_plugins.hydra_submitit_launcher:
    level: WARNING
  hydra_plugins.casi_ray_launcher:
    level: WARNING
disable_existing_loggers: false
