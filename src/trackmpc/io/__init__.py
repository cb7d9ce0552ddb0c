"""Files in and out: run logs (Parquet, CSV, MCAP with ROS 2 schemas) and the one output-folder
rule that keeps a user's files safe."""
