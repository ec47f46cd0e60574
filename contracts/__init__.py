"""contracts: what the stages and the application share, and nothing else.

The scene file's schema and its cross-references (scene, references), the FE body and ROM file
formats (rom; the FE file's reader and writer are preprocess.fe_file), the build cache's names
(cache), content hashes (hashing), input errors (errors), atomic files and output checks
(files), progress and warnings (progress), Ctrl-C (interrupt) and MPI helpers (parallel).
Everything above imports from here; nothing here imports the stages or the application.
"""
