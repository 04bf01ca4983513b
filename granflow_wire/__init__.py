"""What the granflow server and its clients share on the wire: response bodies, job states,
field and solver names, array encoding and Gymnasium space descriptions.

Importing it needs pydantic, numpy, gymnasium and the scene schema, but not FastAPI,
the server, h5py or numba.
"""
