"""Study trials at run time: their live sessions, their recording, their ends."""
