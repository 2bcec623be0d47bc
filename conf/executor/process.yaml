# Processes kept for the run; the defaults are codesign.app.config.ExecutorConfig's.
name: process
