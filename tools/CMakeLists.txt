# Command-line programs; the scripts beside this file (setup, demo, test, bench)
# drive the build.
