"""Run an unchanged MAVSDK-Python example with the gRPC binding under the name it imports."""
import importlib
import pkgutil
import runpy
import sys

import mavsdk_grpc

sys.modules["mavsdk"] = mavsdk_grpc
for module in pkgutil.iter_modules(mavsdk_grpc.__path__):
    sys.modules[f"mavsdk.{module.name}"] = importlib.import_module(f"mavsdk_grpc.{module.name}")
script = sys.argv[1]
sys.argv = sys.argv[1:]
runpy.run_path(script, run_name="__main__")
