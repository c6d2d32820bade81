# The GP model of the human (S3).
initial_signal_variance: 1.0      # S3 starting value of the fit
initial_lengthscale: 1.0          # S3 starting value of every ARD lengthscale
initial_noise_variance: 1.0       # S3
noise_jitter: 1.0e-5              # S3 noise variance fixed at its optimum + 1e-5
max_points: 100                   # S3 padded buffer capacity (45 initial + at most 50 steps)
buffer_sizes: [48, 56, 64, 80]    # smaller buffers while the data are few (exact; faster solves)
