# A foreign Modbus device for the driver tests: Debian's python3-pymodbus (3.0.0rc1), run with
# /usr/bin/python3. Holding registers 0..99 hold their own address, input registers 0..15 hold
# 7; reading holding registers at 50 or above is a device failure (exception 04).
# Usage: pymodbus_peer.py tcp PORT | pymodbus_peer.py rtu SERIAL UNIT (answers that unit only)
import asyncio
import sys

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server import StartAsyncSerialServer, StartTcpServer
from pymodbus.transaction import ModbusRtuFramer


class FailingAbove50(ModbusSequentialDataBlock):
    def getValues(self, address, count=1):
        if address + count > 50:
            raise RuntimeError("device failure")
        return super().getValues(address, count)


store = ModbusSlaveContext(
    di=ModbusSequentialDataBlock(0, [0] * 16),
    co=ModbusSequentialDataBlock(0, [0] * 16),
    hr=FailingAbove50(0, list(range(100))),
    ir=ModbusSequentialDataBlock(0, [7] * 16),
    zero_mode=True,  # PDU address N is block[N] (pymodbus' default is N + 1)
)
if sys.argv[1] == "tcp":
    StartTcpServer(context=ModbusServerContext(slaves=store, single=True),
                   address=("127.0.0.1", int(sys.argv[2])))
else:
    context = ModbusServerContext(slaves={int(sys.argv[3]): store}, single=False)
    asyncio.run(StartAsyncSerialServer(context=context, framer=ModbusRtuFramer,
                                       port=sys.argv[2], baudrate=19200,
                                       ignore_missing_slaves=True))
